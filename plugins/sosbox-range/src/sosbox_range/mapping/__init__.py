"""Beacon mapping: options, the per-beacon search, the batch over executors, calibration."""
