# A 320 x 180, 60-frame clip for tests: rendered in about a second.
name: tiny
frames: 60
fps: 25.0
camera: {width: 320, height: 180, hfov_deg: 69.0}
flight:
  altitude_m: 30.0
  heading_deg: 20.0
  segments:
    - {duration_s: 1.2, velocity_mps: [1.5, 0.5], yaw_rate_dps: 4.0, climb_mps: 0.0}
crowd: {people: 40, clusters: 1}
scene: {clutter_per_100m2: 0.5, occluder_fraction: 0.05}
imaging: {noise_std: 2.0}
