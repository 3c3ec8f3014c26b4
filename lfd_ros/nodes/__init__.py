"""The ROS 2 side of lfd_ros: thin rclpy nodes around the ROS-free core.

- :mod:`lfd_ros.nodes.learner`: fits models from bags, publishes them on ``~/model``;
- :mod:`lfd_ros.nodes.generator`: runs a model at a fixed rate, publishes commands;
- :mod:`lfd_ros.nodes.sim_robot`: a kinematic robot stand-in.
"""
