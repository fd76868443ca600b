# Per-pixel PBR shading by pyrender with the sampled lights (slower on a CPU rasteriser; cheap on
# a GPU). Everything else as camera.yaml.
lighting:
  shading: pbr
