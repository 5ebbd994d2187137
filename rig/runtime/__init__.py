"""The real-time runtime: the control loop, its clocks, safety and statistics."""
