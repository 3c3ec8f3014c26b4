# Parameters of the scripted human (lfd_ros/nodes/scripted_human.py): a therapist holding
# the 7-joint Panda-like master of config/teleop_mapping.yaml, pushing a sim_robot in effort
# mode along a reach and correcting the UR-like slave through the inverse of that mapping.
#   ros2 run lfd_ros sim_robot --ros-args -r __ns:=/master --params-file config/sim_robot.yaml \
#       -p command_interface:=effort -p state_topic:=/master/joint_states
#   ros2 run lfd_ros scripted_human --ros-args --params-file config/scripted_human.yaml
#   ros2 service call /scripted_human/start std_srvs/srv/Trigger
# A child on the slave instead:
#   ... -p role:=child -p joint_names:=[...slave joints...] -p state_topic:=/slave/joint_states \
#       -p force_topic:=/slave/sim_robot/external_force -p reference_positions:=[...]
# Write doubles with a decimal point (0.0, not 0): ROS 2 parameters are typed. Per-joint
# lists take one value (every joint) or one per joint of joint_names.
scripted_human:
  ros__parameters:
    role: therapist                         # therapist (pushes the master along the motion, corrects the slave) | child (its own weak, late, trembling effort on the slave)
    joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]  # the joints of the arm this human holds, by name; order of force_topic and ~/target
    state_topic: /master/joint_states       # sensor_msgs/JointState of that arm (therapist: the master, child: the slave)
    force_topic: /master/sim_robot/external_force  # the push, std_msgs/Float64MultiArray in joint_names order, N m (sim_robot's ~/external_force)
    rate_hz: 100.0                          # tick and publishing rate, Hz
    state_timeout: 0.1                      # s: an older own-arm state -> zero force; an older slave state -> no correction; (0, 60]
    start_on_launch: false                  # start the script at once (else: ros2 service call /scripted_human/start std_srvs/srv/Trigger)
    reference_times: [0.0, 2.0, 3.5]        # waypoint times, s, strictly increasing from 0.0 (minimum-jerk between them, at rest at each)
    reference_positions: [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8, 0.4, -0.4, 0.0, -2.0, 0.0, 1.9, 0.8, 0.6, -0.6, 0.0, -1.8, 0.0, 2.0, 0.8]  # K x D row major (waypoint after waypoint), rad, in this arm's joint space
    slave_state_topic: /slave/joint_states  # therapist: the slave's sensor_msgs/JointState
    slave_joints: [shoulder_pan_joint, shoulder_lift_joint, "", elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]  # therapist: per master joint its slave joint ("" = none: no correction on it); [""] = no slave at all
    slave_sign: [1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0]  # therapist: per master joint +1/-1 of q_s = sign scale q_m + offset (config/teleop_mapping.yaml's map)
    slave_scale: [1.0]                      # therapist: slave rad per master rad, > 0
    slave_offset: [0.0, -0.8, 0.0, -0.8, -1.57, 0.0, 0.0]  # therapist: rad added after the scaling
    tracking_stiffness: [200.0]             # therapist: K_t >= 0, N m/rad, moving the master along the motion
    tracking_damping: [30.0]                # therapist: D_t >= 0, N m s/rad
    correction_stiffness: [100.0]           # therapist: K_c >= 0, N m/rad, on the slave's deviation from the reference
    correction_damping: [0.0]               # therapist: D_c >= 0, N m s/rad, on the slave's velocity error
    gain: [20.0]                            # child: k >= 0, N m/rad, its weak pull toward the target
    damping: [0.0]                          # child: d >= 0, N m s/rad, on its own perceived velocity
    delay: 0.3                              # child: s, how late it perceives the target and its arm; [0, 10]
    tremor_amplitude: [1.0]                 # child: A >= 0, N m, of the tremor sinusoid
    tremor_frequency: 4.0                   # child: Hz, of the tremor; (0, 1000]
    noise_std: 0.3                          # child: N m, white noise on its effort; [0, 1000]
    seed: 0                                 # child: seed of the tremor phases and the noise, >= 0
    max_effort: 0.0                         # limit on the norm of the push, N m (0.0 = none)
