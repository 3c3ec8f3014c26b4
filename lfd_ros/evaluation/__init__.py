"""How good a model is (ROS-free): distances between trajectories (DTW, RMSE), rolling a
model out against its demonstrations, and figures."""
