# Clutter and variety (domain randomisation, as Tobin et al. 2017 and Tremblay et al. 2018): 5-30
# distractors of varied shapes (boxes, cylinders, tori, extrusions, convex hulls, flat and thin
# things, deformed primitives, look-alikes of the categories; datagen.scene.clutter), most wearing
# patterns or crops of the training photos, placed in a random order with
# the objects, so that they stand among, behind and in front of them (one
# in ten floating, turned at random); table tops textured with patterns and photo crops too;
# backgrounds cropped from the built-in training photos (datagen.scene.photo_sets: never the
# held-out ones); cameras 0.3-3 m away, 10-80 deg above the table, aimed at the category objects.
# Distractors are class 0: in the masks and meta lines, never in the labels. Everything else as
# camera.yaml.
camera:
  distance_m: [0.3, 3.0]
  elevation_deg: [10.0, 80.0]
  aim_at_distractors: false
scene:
  distractors: [5, 30]
  distractor_shapes: varied
  distractor_scale_m: [0.04, 0.45]
  interleave_distractors: true
  flying_distractors: 0.1
  table_size_m: [1.5, 4.0]
  table_textures: varied
backgrounds:
  photos: training
materials:
  pattern_probability: 0.3
  distractor_pattern_probability: 0.7
