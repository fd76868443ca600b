# The small CPU recipe as it stood on 2026-12-13 (the baseline row of benchmarks/bench_levers.py):
# 160x120, batch 8, 30 % of the steps mask-only, RAdam 1e-3 with ReduceLROnPlateau, the paper's
# loss weights, default photometric augmentation, no pretrained encoder. Steps are set by the
# benchmark (the 20-minute budget); see configs/train/cpu_small.yaml for the current recipe.
output_dir: out/train_cpu_small_2026_12_13
device: cpu
threads: null
data:
  train: null
  val: null
  size: [160, 120]
  # was `camera` until 2026-12-22: the default renders it trained on state CAMERA's camera in
  # their manifests, so null reads the same numbers, and a render of another camera is read with
  # its own (an override is data.intrinsics=... on the command line, announced by fpc-train)
  intrinsics: null
  workers: 1
  max_val_views: 100
model:
  backbone: resnet18
  pyramid_channels: 32
  segmentation_channels: 32
  dropout: 0.0
optim:
  batch_size: 8
  lr: 1.0e-3
  weight_decay: 3.0e-4
  grad_clip_norm: 10.0
  plateau_factor: 0.25
  plateau_patience: 2
schedule:
  stage1_steps: 720
  stage2_steps: 1680
  log_every_steps: 10
  val_every_steps: 300
  ckpt_every_steps: 100
loss:
  min_instance_area: 5
val:
  min_instance_area: 10
  num_hypotheses: 128
