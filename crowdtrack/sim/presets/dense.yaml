# A dense crowd: 2,500 people under a drone hovering at 60 m, slowly turning.
name: dense
frames: 200
fps: 25.0
camera: {width: 1920, height: 1080, hfov_deg: 69.0}
flight:
  altitude_m: 60.0
  segments:
    - {duration_s: 8.0, yaw_rate_dps: 3.0}
crowd: {people: 2500, area_m: [80.0, 48.0], standing_fraction: 0.4, clusters: 6, cluster_radius_m: 4.0, flows: 2}
scene: {clutter_per_100m2: 0.2, occluder_fraction: 0.02}
