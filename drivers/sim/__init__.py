"""The simulator: the robots' plants, their components, disturbances, faults, the
in-process backends and the robot-side emulation of the buses."""

#: plant steps a control period, at most: beyond this a period takes seconds of the
#: machine (at about 1.6 us a step) and a run can no longer keep any rate
MAX_SUBSTEPS = 1000
