"""The top layer: the runtime (the one control loop), the robot kinds, scenarios,
analysis, the commands, the reproductions and the benchmarks (docs/architecture.md)."""
