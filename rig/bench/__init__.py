"""``rig bench``: the benchmarks."""
