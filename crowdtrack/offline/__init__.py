"""Offline (whole-sequence) trackers: the GOG baseline."""
