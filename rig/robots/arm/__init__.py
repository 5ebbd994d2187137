"""The 2-DOF arm of paper 002: its kind."""
