"""`datagen labels`: the `_label.pkl` of every view of a NOCS release (CAMERA, REAL275), made as the
field makes them (layout and models, alignment, NOCS's test-set ground truth, the run)."""
