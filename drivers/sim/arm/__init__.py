"""The 2-DOF arm of paper 002."""
