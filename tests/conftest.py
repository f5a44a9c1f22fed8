import os

# Headless rendering; must be set before the first import of mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")
