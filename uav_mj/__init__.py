"""uav-mj: a MuJoCo evaluation harness for vision-based UAV collision avoidance."""
