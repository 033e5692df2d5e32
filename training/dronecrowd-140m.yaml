# dronecrowd-like from 140 m, darker and with more clutter: training data for the localiser.
name: dronecrowd-140m
frames: 20
camera: {width: 1920, height: 1080, hfov_deg: 69.0}
flight: {altitude_m: 140.0, heading_deg: 40.0}
crowd: {people: 400, standing_fraction: 0.3, clusters: 4}
scene: {clutter_per_100m2: 0.5, occluder_fraction: 0.04, dark_ground: 0.4}
look: {dark_clothes: 0.4}
imaging: {noise_std: 4.0, motion_blur: 0.0}
