# Parameters of the simulated robot (lfd_ros/nodes/sim_robot.py): a 7-joint Panda-like arm
# taking forward-velocity-controller commands.
#   ros2 run lfd_ros sim_robot --ros-args --params-file config/sim_robot.yaml
# Write doubles with a decimal point (0.0, not 0): ROS 2 parameters are typed.
sim_robot:
  ros__parameters:
    mode: joint                             # joint (Float64MultiArray in, JointState out) | pose (TwistStamped or PoseStamped in, PoseStamped out)
    command_interface: velocity             # velocity (rad/s, m/s) | position (targets, followed within velocity_limits)
    joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]  # joint mode: joints, in command order
    initial_positions: [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]  # start, rad (pose mode: x y z qx qy qz qw); [] = zeros / identity
    position_lower: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]  # rad, never exceeded; [] = none
    position_upper: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]  # rad, never exceeded; [] = none
    velocity_limits: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]  # |rad/s|, commands clipped to them; [] = none
    command_topic: /forward_velocity_controller/commands  # commands in
    state_topic: /joint_states              # state out
    frame_id: base_link                     # pose mode: frame of the published pose
    rate_hz: 200.0                          # step (integration and publishing) rate, Hz; each step integrates the real elapsed time (at most 1 s)
    noise_std: 0.0                          # white noise on the published state (units of the state), never on the true state
    latency: 0.0                            # command (actuation) latency, s: a command takes effect this long after it arrived; [0, 10]
    command_timeout: 0.5                    # s (like diff_drive_controller's cmd_vel_timeout): velocity zero when no command took effect for this long; 0.0 = hold the last command forever; [0, 60]
    state_latency: 0.0                      # state latency, s: each state is stamped when measured and published this long later; [0, 10]
