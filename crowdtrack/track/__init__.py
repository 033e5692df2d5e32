"""Online point tracking: Kalman filter, gated assignment, the tracker and its configuration."""
