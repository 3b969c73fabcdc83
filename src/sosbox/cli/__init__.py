"""The ``sosbox`` command line."""
