"""A run's metrics and figures: the analyze CLI (report), metrics, plots."""
