"""Controllers of the two-wheeled mobile pendulum (paper 004): the LQG design and its
Kalman tilt, the cascade fuzzy scheme FLC1-FLC3, and the rig's AFC scheme for it."""
