"""The experiments layer: scenario files, teaching, runs, their metrics and figures."""
