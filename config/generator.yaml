# Parameters of the generator node (lfd_ros/nodes/generator.py); these are its defaults.
#   ros2 run lfd_ros generator --ros-args --params-file config/generator.yaml
generator:
  ros__parameters:
    rate_hz: 100.0                          # control rate, up to 1000 Hz
    model_topic: /learner/model             # std_msgs/String with the model JSON (latched)
    model_file: ""                          # or a model JSON file ("" = use model_topic)
    state_source: joint_state               # joint_state | pose | tf
    state_topic: /joint_states              # JointState or PoseStamped
    base_frame: base_link                   # state_source tf
    tip_frame: tool0                        # state_source tf
    outputs: [velocity_commands]            # velocity_commands position_commands twist pose joint_state
    command_topic: /forward_velocity_controller/commands
    position_command_topic: /forward_position_controller/commands
    controller_joints: [""]                 # controller joint order ("" = the model's order)
    twist_topic: /servo_node/delta_twist_cmds   # MoveIt Servo
    twist_frame: base_link
    pose_topic: ~/target_pose               # e.g. cartesian_controllers' target_frame
    pose_frame: base_link
    joint_state_topic: ~/desired_joint_states
    autostart: true                         # move as soon as a model and a state are there
    state_timeout: 0.1                      # s: older state -> zero command (watchdog)
    speed_scaling: 1.0                      # speed override in [0, 1]
    tracking_gain: 10.0                     # DMP: v = v_ref + gain (y_ref - y), 1/s
    # Limits, one value for every dimension or one per dimension (default: none):
    # max_velocity: [1.0]                   # units/s
    # max_acceleration: [5.0]               # units/s^2
    # workspace_lower: [-1.0, -1.0, 0.0]
    # workspace_upper: [1.0, 1.0, 1.5]
