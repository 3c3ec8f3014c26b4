# Parameters of the tele-cooperative mapping node (lfd_ros/nodes/teleop_mapping.py): a
# 7-joint Panda-like master driving a 6-joint UR-like slave in joint space.
#   ros2 run lfd_ros teleop_mapping --ros-args --params-file config/teleop_mapping.yaml
# Write doubles with a decimal point (0.0, not 0): ROS 2 parameters are typed. Per-joint
# lists take one value (every joint) or one per slave joint ([] = none / the default).
teleop_mapping:
  ros__parameters:
    rate_hz: 200.0                          # control rate, Hz
    mapping_space: joint                    # joint (JointState in, joint commands and efforts out) | pose (PoseStamped in, TwistStamped/PoseStamped out, WrenchStamped to the master)
    master_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    slave_joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
    # Per slave joint: the master joint it follows (index into master_joints; -1 = none,
    # the joint holds its offset), sign (+1/-1), scale (slave rad per master rad, > 0),
    # offset (rad) and the limits of its reference (rad).
    master_index: [0, 1, 3, 4, 5, 6]
    sign: [1.0, 1.0, -1.0, 1.0, 1.0, 1.0]
    scale: [1.0]
    offset: [0.0, -0.8, -0.8, -1.57, 0.0, 0.0]
    slave_lower: [-3.14, -3.14, -3.14, -3.14, -3.14, -3.14]
    slave_upper: [3.14, 3.14, 3.14, 3.14, 3.14, 3.14]
    master_state_topic: /master/joint_states            # sensor_msgs/JointState
    slave_state_topic: /slave/joint_states              # sensor_msgs/JointState
    contact_wrench_topic: ""                            # slave F/T sensor, WrenchStamped ("" = none)
    # contact_effort_matrix: N x 6 doubles, row major (J^T near the working pose), to
    # reflect the wrench to the master; left out = the wrench is watched and recorded only.
    command_interface: velocity                         # velocity | position | effort
    command_topic: /slave/forward_velocity_controller/commands   # Float64MultiArray, slave_joints order
    master_effort_topic: /master/forward_effort_controller/commands  # Float64MultiArray, master_joints order
    # Slave tracking PID (derivative on the measurement, conditional anti-windup); its
    # output limits are max_velocity (velocity, position) or max_effort (effort).
    kp: [5.0]                               # 1/s (velocity), N m/rad (effort)
    ki: [0.5]
    kd: [0.0]
    derivative_time_constant: 0.0           # s
    anti_windup: true
    max_velocity: [1.0]                     # |rad/s| per slave joint
    max_effort: [10.0]                      # |N m| per slave joint (effort interface)
    # Force feedback to the master: K (q_s - q_ref) - D dq_ref + c J^T w, saturated.
    coupling_stiffness: [2.0]               # N m/rad
    coupling_damping: [0.05]                # N m s/rad
    contact_force_scale: 1.0
    max_force: 5.0                          # N m, norm in slave joint space (0.0 = none)
    max_master_effort: [2.0]                # |N m| per master joint
    state_timeout: 0.1                      # s: an older input -> slave holds, force zero
    # mapping_space pose: master pose -> slave pose target p_s = clip(R S p_m + t) (the
    # state topics carry PoseStamped; the per-joint lists above then take 1 or 3 values,
    # x y z; workspace_lower / workspace_upper: 3 values each, left out = free).
    position_scale: [1.0]                   # slave m per master m (1 or 3 values)
    base_rotation: [0.0, 0.0, 0.0, 1.0]     # master base in the slave base, x y z w
    base_translation: [0.0, 0.0, 0.0]       # m: where the master origin lands
    orientation: pass                       # pass | fixed | ignore
    fixed_orientation: [0.0, 0.0, 0.0, 1.0] # orientation fixed: the slave's, x y z w
    tool_rotation: [0.0, 0.0, 0.0, 1.0]     # orientation pass: slave tool seen from the master's
    orientation_gain: 2.0                   # velocity: rad/s per rad of orientation error
    max_angular_velocity: 1.0               # rad/s
    slave_frame: base_link                  # frame_id of the TwistStamped / PoseStamped command
    master_frame: base_link                 # frame_id of the master WrenchStamped
    master_wrench_topic: /master/wrench_command   # WrenchStamped force feedback (Geomagic Touch / Phantom convention)
    start_enabled: false                    # a dead-man: ~/enable to start
    record_directory: demonstrations        # ~/record/start writes its bags here
    # Robotic assistance (joint space): the slave alone gives the learned assistance
    # F = g [K(phase) (q_ref - q) + D(phase) (dq_ref - dq)], as effort or admittance velocity.
    mode: teleoperation                     # teleoperation (the slave follows the master) | assistance
    assistance_model_file: ""               # assistance model JSON, loaded at start and when set, off the control thread ("" = none)
    assistance_model_topic: /learner/model  # std_msgs/String model JSON (the learner's ~/model); other model types are refused ("" = none)
    max_model_bytes: 67108864               # larger model JSON is refused unread (64 MiB)
    assistance_gain: 1.0                    # g in [0, 1]: the share of the learned help (0 = none; fade it as the user improves)
    admittance_damping: [20.0]              # velocity / position interfaces: N m s/rad per slave joint, > 0
