"""The grasp network of paper §V: PointNet++ MSG backbone, heads, losses, training and prediction."""
