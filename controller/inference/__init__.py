"""Inference engines for the inertia estimators: Laser Simulator Logic and type-1 Mamdani."""

from .laser import LaserSimulator, LaserSimulatorInference, LinguisticVariable
from .mamdani import MamdaniTriangles, triangle

__all__ = ["LinguisticVariable", "LaserSimulator", "LaserSimulatorInference", "MamdaniTriangles", "triangle"]
