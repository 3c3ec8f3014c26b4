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
    reference_topic: /teleop_mapping/reference  # the reference the slave was pulled to (the mapped master)
    force_topic: /teleop_mapping/slave_force    # the coupling force on the slave, in the state's order
    model_type: dmp          # dmp | cartesian_dmp | seds | gmr | jtds | assistance | lpvds
    n_weights: 50            # basis functions per dimension [dmp, cartesian_dmp]; 0 = automatic for dmp: DTW elbow
    phase_stop_gain: 100.0   # phase stopping gain α_e while the robot lags, 1/unit² (0 = off) [dmp, cartesian_dmp]
    n_components: 5          # Gaussians K [seds, gmr, jtds, assistance, lpvds]; 0 = automatic for seds: by k_selection (held-out reproduction, or BIC); 0 = automatic for gmr: by k_selection (held-out reproduction, or BIC); 0 = automatic for jtds: held-out reproduction, 3-fold over demonstrations; 0 = automatic for lpvds: pc_gmm: the sampler's K; em: held-out reproduction
    k_selection: reproduction  # how n_components 0 chooses K (the DTW of held-out demonstrations' reproductions, or the BIC of the EM mixture): reproduction | bic [seds, gmr]
    objective: mse           # fit objective: mse | likelihood [seds]
    robot: panda             # bundled robot (panda, iiwa14), a URDF file, or robot_description (the learner: the URDF on its robot_description_topic) [jtds]
    base_link: ""            # URDF link the chain starts at ("" = the bundled robot's base) [jtds]
    tip_link: ""             # URDF link whose point reaches the target ("" = the bundled robot's flange) [jtds]
    embedding: kpca          # joint-space embedding of the mixture: none | pca | kpca [jtds]
    embedding_variance: 0.95 # variance fraction the embedding keeps [jtds]
    embedding_dimension: 0   # embedding coordinates kept (0 = as many as embedding_variance needs) [jtds]
    kernel_width: 0.0        # kernel PCA width, rad (0 = median distance) [jtds]
    synergy_epsilon: 0.001   # smallest eigenvalue of every synergy matrix (the stability certificate) [jtds]
    goal_tolerance: 0.005    # a run is done within this distance of its task-space target, m [jtds]
    n_phase_nodes: 21        # phase nodes of the stiffness and damping [assistance]
    phase_bandwidth: 0.05    # width of each phase node's window, in phase [assistance]
    mixture: pc_gmm          # position mixture (pc_gmm finds K itself and ignores n_components): pc_gmm | em [lpvds]
    lyapunov: p_qlf          # Lyapunov function of the stability constraint (p_qlf: xᵀPx with P learned; qlf: ‖x‖²): p_qlf | qlf [lpvds]
    resample_hz: 100.0       # 0 = keep the recorded rate
    smooth_window_s: 0.1     # Savitzky-Golay window (0 = no smoothing)
    trim_threshold: 0.01     # trim still start/end below this speed (0 = keep)
    robot_description_topic: /robot_description  # std_msgs/String URDF for robot: robot_description
    output_path: ""          # also write the model JSON here
    fit_on_start: true
    refit_on_recorded: ""    # std_msgs/String topic of recorded bag paths, e.g. /recorder/recorded: add each to bag_paths and fit again ("" = off)
