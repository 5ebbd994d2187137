"""Each robot's equations of motion, written once (the controllers' nominal models and the
simulator's true ones)."""
