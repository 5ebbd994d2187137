"""The simulator: the robots' plants, their components, disturbances, faults, the
in-process backends and the robot-side emulation of the buses."""
