"""Planning: missions through a world with OMPL's RRT*, their metrics, and the run pipeline."""
