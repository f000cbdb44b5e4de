"""Simulation: the only package that imports pybullet (worlds, robot, stereo rig, contacts, sensor model)."""
