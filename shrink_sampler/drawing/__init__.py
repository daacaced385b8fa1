"""Pictures: top-down matplotlib drawings and headless pybullet renders of worlds and paths."""
