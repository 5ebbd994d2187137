"""The two-wheeled inverted pendulum of paper 004: its kind."""
