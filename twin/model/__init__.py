"""The case and what it defines: schema, signals, kinematics, process, line cycle, forces, MJCF, trajectory."""
