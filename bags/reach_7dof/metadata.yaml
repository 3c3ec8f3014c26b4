rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 48850000000
  files:
  - duration:
      nanoseconds: 48850000000
    message_count: 3555
    path: reach_7dof.mcap
    starting_time:
      nanoseconds_since_epoch: 950000000
  message_count: 3555
  relative_file_paths:
  - reach_7dof.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 950000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 20
    topic_metadata:
      name: /demonstration_active
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Bool
      type_description_hash: 
        RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9
  - message_count: 3535
    topic_metadata:
      name: /joint_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
