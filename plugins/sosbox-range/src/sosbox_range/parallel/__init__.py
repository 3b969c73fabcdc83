"""Running beacons in parallel: the process pool, its workers, the executors."""
