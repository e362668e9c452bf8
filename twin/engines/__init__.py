"""The engines that turn a case into a Trajectory: the MuJoCo twin, the exact and thesis linear models, the matrix pencil."""
