"""The plugin's commands: ``sosbox map`` and ``sosbox calibrate``."""
