"""Robot localization against known beacons: epochs, motion bounds, epoch searches, the tube."""
