# Procedural objects wearing patterns: half of the category objects' parts (mug handles excepted)
# get a label, stripes, checks or dots wrapped around them. Everything else as camera.yaml.
materials:
  pattern_probability: 0.5
  patterns: [label, stripes, checks, dots]
