# UP-COUNT-like: a moving drone (translation, yaw, climb and descent over 30 - 100 m), scaled down
# from 4K to 1920 x 1080 to keep files small; set camera width/height to 3840 x 2160 for full size.
name: upcount-like
frames: 400
fps: 25.0
camera: {width: 1920, height: 1080, hfov_deg: 69.0}
flight:
  altitude_m: 40.0
  heading_deg: 90.0
  segments:
    - {duration_s: 3.0, velocity_mps: [3.0, 0.0]}
    - {duration_s: 4.0, velocity_mps: [2.0, 2.0], yaw_rate_dps: 10.0, climb_mps: 8.0}
    - {duration_s: 4.0, velocity_mps: [-2.0, 1.0], yaw_rate_dps: -6.0, climb_mps: 6.0}
    - {duration_s: 5.0, velocity_mps: [0.0, -3.0], climb_mps: -6.0}
crowd: {people: 250, standing_fraction: 0.2, clusters: 2, flows: 3}
scene: {clutter_per_100m2: 0.3, occluder_fraction: 0.04}
imaging: {noise_std: 3.0, motion_blur: 0.5}
