"""How good a model is (ROS-free): rolling a model out against its demonstrations,
hyperparameter sweeps and figures. The distances between trajectories (DTW, RMSE, e-dot,
SEA) are a layer below, :mod:`lfd_ros.metrics`."""
