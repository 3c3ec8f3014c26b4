# Parameters of the simulated robot (lfd_ros/nodes/sim_robot.py): a 7-joint Panda-like arm
# taking forward-velocity-controller commands.
#   ros2 run lfd_ros sim_robot --ros-args --params-file config/sim_robot.yaml
# A dynamic arm (a mass-damper per joint, pushed by effort commands plus an external force):
#   ... --params-file config/sim_robot.yaml -p command_interface:=effort \
#       -p command_topic:=/forward_effort_controller/commands
# Write doubles with a decimal point (0.0, not 0): ROS 2 parameters are typed.
sim_robot:
  ros__parameters:
    mode: joint                             # joint (Float64MultiArray in, JointState out) | pose (TwistStamped or PoseStamped in, PoseStamped out)
    command_interface: velocity             # velocity (rad/s, m/s) | position (targets, followed within velocity_limits) | effort (N m or N; pose mode: WrenchStamped force x y z): mass-damper per joint (axis)
    joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]  # joint mode: joints, in command order
    initial_positions: [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]  # start, rad (pose mode: x y z qx qy qz qw); [] = zeros / identity
    position_lower: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]  # rad, never exceeded; [] = none
    position_upper: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]  # rad, never exceeded; [] = none
    velocity_limits: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]  # |rad/s|, commands clipped to them; [] = none
    command_topic: /forward_velocity_controller/commands  # commands in (effort: e.g. /forward_effort_controller/commands)
    external_force_topic: ~/external_force  # effort interface: external force in, added to the effort (joint: Float64MultiArray, one per joint; pose: WrenchStamped force x y z)
    state_topic: /joint_states              # state out
    frame_id: base_link                     # pose mode: frame of the published pose
    rate_hz: 200.0                          # step (integration and publishing) rate, Hz; each step integrates the real elapsed time (at most 1 s)
    noise_std: 0.0                          # white noise on the published state (units of the state), never on the true state
    latency: 0.0                            # command (actuation) latency, s: a command takes effect this long after it arrived; [0, 10]
    command_timeout: 0.5                    # s (like diff_drive_controller's cmd_vel_timeout): velocity (effort) zero when no command took effect for this long, and an external force older than this counts as zero; 0.0 = hold the last command forever; [0, 60]
    mass: [1.0]                             # effort interface: kg (kg m^2 for a joint), > 0; one value or one per joint (pose mode: x y z)
    damping: [10.0]                         # effort interface: N s/m (N m s/rad), >= 0; one value or one per joint; terminal velocity = effort / damping
    state_latency: 0.0                      # state latency, s: each state is stamped when measured and published this long later; [0, 10]
