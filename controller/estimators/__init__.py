"""Estimators used by the controller (e.g. the inertia-moment estimators of paper 000, section 6.4)."""
