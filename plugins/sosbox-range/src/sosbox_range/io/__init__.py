"""Readers of the plugin's input files: measurements, trajectories, truths, bundled data."""
