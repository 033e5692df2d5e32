# dronecrowd-like at 50 m (DroneCrowd's "large objects" altitude): training data for the localiser.
name: dronecrowd-50m
frames: 20
camera: {width: 1920, height: 1080, hfov_deg: 69.0}
flight: {altitude_m: 50.0, vibration_deg: 0.03, vibration_m: 0.02}
crowd: {people: 120, standing_fraction: 0.3, clusters: 2}
scene: {clutter_per_100m2: 0.3, occluder_fraction: 0.03}
imaging: {noise_std: 3.0, motion_blur: 0.0}
