"""graspforge: anthropomorphic-hand grasp datasets and models, end to end."""

import os

# MuJoCo picks its GL backend when first imported: headless EGL unless the user chose another.
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("EGL_PLATFORM", "surfaceless")

__version__ = "0.1.0"
