# Parameters of the recorder node (lfd_ros/nodes/recorder.py): kinesthetic teaching, one
# bag per demonstration, marked on /demonstration_active like teleop_mapping's bags.
#   ros2 run lfd_ros recorder --ros-args --params-file config/recorder.yaml
#   ros2 service call /recorder/start std_srvs/srv/Trigger   (then /recorder/stop)
recorder:
  ros__parameters:
    topics: [/joint_states]                 # recorded whole; types from the ROS graph: JointState, PoseStamped, PointStamped, WrenchStamped, TFMessage
    required_topics: [""]                   # must have delivered a message before a start ("" / [] = all of topics)
    record_directory: demonstrations        # one bag per start/stop is written here
    trigger_topic: ~/trigger                # std_msgs/Bool (pedal, button): True starts, False stops, repeats ignored
