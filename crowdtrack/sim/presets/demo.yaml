# The demo clip of `crowdtrack demo`: 960 x 540 with the ground sampling of dronecrowd-like at 100 m
# (a narrower lens: people as large in pixels as the shipped localiser and classifier were trained on),
# a drone drifting and turning slowly over about 120 people.
name: demo
frames: 100
fps: 25.0
camera: {width: 960, height: 540, hfov_deg: 37.9}
flight:
  altitude_m: 100.0
  heading_deg: 10.0
  segments:
    - {duration_s: 8.0, velocity_mps: [1.5, 0.5], yaw_rate_dps: 2.0}
crowd: {people: 120, standing_fraction: 0.3, clusters: 2, flows: 2}
scene: {clutter_per_100m2: 0.25, occluder_fraction: 0.03}
imaging: {noise_std: 3.0, motion_blur: 0.0}
