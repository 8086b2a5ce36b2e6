"""graspforge: anthropomorphic-hand grasp datasets and models, end to end."""

__version__ = "0.1.0"
