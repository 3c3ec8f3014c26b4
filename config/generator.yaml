# Parameters of the generator node (lfd_ros/nodes/generator.py): its defaults, with the
# Panda arm's joint limits as workspace bounds (the node's own default is none).
#   ros2 run lfd_ros generator --ros-args --params-file config/generator.yaml
generator:
  ros__parameters:
    rate_hz: 100.0                          # control rate, up to 1000 Hz
    model_topic: /learner/model             # std_msgs/String with the model JSON (latched)
    model_file: ""                          # or a model JSON file ("" = use model_topic)
    max_model_bytes: 67108864               # larger model JSON is refused unread (64 MiB)
    state_source: joint_state               # joint_state | pose | tf
    state_topic: /joint_states              # JointState or PoseStamped
    base_frame: base_link                   # state_source tf
    tip_frame: tool0                        # state_source tf
    outputs: [velocity_commands]            # velocity_commands position_commands twist pose joint_state
                                            # trajectory
    command_topic: /forward_velocity_controller/commands
    position_command_topic: /forward_position_controller/commands
    controller_joints: [""]                 # controller joint order ("" = the model's order)
    twist_topic: /servo_node/delta_twist_cmds   # MoveIt Servo
    twist_frame: base_link
    pose_topic: ~/target_pose               # e.g. cartesian_controllers' target_frame
    pose_frame: base_link
    joint_state_topic: ~/desired_joint_states
    # outputs trajectory (joint models): the model's rollout from the measured state, re-sent
    # at trajectory_rate_hz; a single holding point whenever the generator holds
    trajectory_topic: /joint_trajectory_controller/joint_trajectory
    trajectory_horizon: 0.5                 # s ahead
    trajectory_points: 10                   # points per trajectory
    trajectory_rate_hz: 20.0                # re-send rate, Hz (the control rate is apart)
    trajectory_joint_names: [""]            # controller joint order ("" = the model's order)
    # ~/markers (MarkerArray, latched; models with x, y(, z) only): docs/rviz.md
    marker_frame: ""                        # "" = pose_frame
    demonstration_bags: [""]                # bags of the demonstrations to draw ("" = none)
    demonstration_topic: ""                 # "" = the bag's pose or point topic
    marker_arrows_per_axis: 9               # velocity-field arrows per axis (0 = none)
    autostart: true                         # move as soon as a model and a state are there
    state_timeout: 0.1                      # s: older state (or a loop stalled longer) -> zero
    speed_scaling: 1.0                      # speed override in [0, 1]
    tracking_gain: 5.0                      # DMP: v = v_ref + gain (y_ref - y), 1/s; stable
                                            # for loop delays up to pi/2/gain = 0.31 s
    actuation_delay: 0.0                    # s: known command -> motion delay of the robot
    delay_compensation: true                # predict the state over its delay, bound the
                                            # gain by it, slow down as it grows
    # Limits, one value for every dimension or one per dimension; x, y, z (and the
    # quaternion rates) are limited as a norm. Conservative defaults: raise them for
    # your robot ([] = no limit).
    max_velocity: [0.5]                     # units/s (rad/s for joints, m/s for x y z)
    max_acceleration: [2.0]                 # units/s^2: also the ramp after a stop
    # Workspace bounds (per dimension; joint limits for a joint model): a model or a
    # ~/goal outside them is refused, and no command leaves them ([] = none). Panda:
    workspace_lower: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    workspace_upper: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    # Task-space goal bounds (x, y, z in the model's base frame, m) for a model whose
    # goal is a tool point (JT-DS): a goal outside them, or beyond the arm's reach, is
    # refused ([] = the reach only). A box in front of the Panda:
    task_workspace_lower: [-0.9, -0.9, 0.0]
    task_workspace_upper: [0.9, 0.9, 1.2]
