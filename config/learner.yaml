# Parameters of the learner node (lfd_ros/nodes/learner.py); these are its defaults.
#   ros2 run lfd_ros learner --ros-args --params-file config/learner.yaml -p bag_paths:="[bags/arm_7dof]"
learner:
  ros__parameters:
    bag_paths: [""]          # bags or folders of bags; "" entries are ignored
    topic: ""                # "" = /joint_states if present, else the first readable topic
    joints: [""]             # JointState joints, in order ("" = all)
    dims: [""]               # dimensions to keep by name, e.g. [x, y] ("" = all)
    parent_frame: ""         # /tf: frame the pose is expressed in
    child_frame: ""          # /tf: frame whose pose is learned
    split: gap               # gap | marker | none
    max_gap: 0.5             # s: a longer pause starts a new demonstration
    marker_topic: ""         # std_msgs/Bool start/stop topic for split: marker
    model_type: dmp          # dmp | cartesian_dmp | seds | gmr
    n_weights: 50            # DMP basis functions per dimension (0 = automatic)
    n_components: 5          # SEDS/GMR Gaussians (0 = automatic)
    objective: mse           # SEDS: mse | likelihood
    phase_stop_gain: 100.0   # DMP phase stopping, 1/unit^2 (0 = off)
    resample_hz: 100.0       # 0 = keep the recorded rate
    smooth_window_s: 0.1     # Savitzky-Golay window (0 = no smoothing)
    trim_threshold: 0.01     # trim still start/end below this speed (0 = keep)
    output_path: ""          # also write the model JSON here
    fit_on_start: true
