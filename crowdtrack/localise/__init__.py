"""The localiser: DOT (paper) and DOT-lite (CPU), post-processing, training."""
