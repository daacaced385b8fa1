"""The robot model (pure numpy): joint layout, limits, dimensions, kinematics and the packaged URDF."""
