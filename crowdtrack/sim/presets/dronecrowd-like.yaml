# DroneCrowd-like: 1920 x 1080, a hovering drone at 100 m ("small objects"), about 200 people
# of DroneCrowd's size (a few pixels) walking, standing and crossing.
name: dronecrowd-like
frames: 300
fps: 25.0
camera: {width: 1920, height: 1080, hfov_deg: 69.0}
flight: {altitude_m: 100.0, heading_deg: 0.0, vibration_deg: 0.03, vibration_m: 0.02}
crowd: {people: 220, standing_fraction: 0.3, clusters: 3, flows: 2}
scene: {clutter_per_100m2: 0.25, occluder_fraction: 0.03}
imaging: {noise_std: 3.0, motion_blur: 0.0}
