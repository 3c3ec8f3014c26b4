rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 31840000000
  files:
  - duration:
      nanoseconds: 31840000000
    message_count: 2295
    path: planar_s_shape.mcap
    starting_time:
      nanoseconds_since_epoch: 950000000
  message_count: 2295
  relative_file_paths:
  - planar_s_shape.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 950000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 14
    topic_metadata:
      name: /demonstration_active
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/Bool
      type_description_hash: 
        RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9
  - message_count: 2281
    topic_metadata:
      name: /stylus/point
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  version: 9
