"""What a run gives: metrics, acceptance criteria, plots, results JSON."""
