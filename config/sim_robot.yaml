# Parameters of the simulated robot (lfd_ros/nodes/sim_robot.py): a 7-joint Panda-like arm
# taking forward-velocity-controller commands.
#   ros2 run lfd_ros sim_robot --ros-args --params-file config/sim_robot.yaml
sim_robot:
  ros__parameters:
    mode: joint                             # joint | pose
    command_interface: velocity             # velocity | position
    joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
    initial_positions: [0.1, -0.7, 0.0, -2.3, 0.0, 1.6, 0.8]
    position_lower: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    position_upper: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    velocity_limits: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
    command_topic: /forward_velocity_controller/commands
    state_topic: /joint_states
    frame_id: base_link
    rate_hz: 200.0
    noise_std: 0.0
    latency: 0.0
