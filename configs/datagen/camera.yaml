# CAMERA-like data: 640x480, CAMERA intrinsics, ten views per scene, 3-6 objects and up to two
# distractors on a table, cameras 0.5-1.5 m away looking down. These are the built-in defaults,
# written out so that a run can start from a file and override a few keys.
image: {width: 640, height: 480}
camera:
  intrinsics: camera
  distance_m: [0.5, 1.5]
  elevation_deg: [25.0, 80.0]
scene:
  views: 10
  objects: [3, 6]
  distractors: [0, 2]
  classes: [1, 2, 3, 4, 5, 6]
lighting:
  shading: baked
