# The small CPU recipe: 160x120, batch 8, a MobileNetV2 encoder started from torchvision's
# ImageNet weights (installed by the set-up from PyPI, sha256-checked), canonical depth (any
# camera's focal length) and zoom augmentation, trained on views reduced from their stored size
# by the preprocessing fpc-infer uses. benchmarks/bench_levers.py measured each change against
# the 2026-12-15 recipe (configs/train/cpu_small_2026-12-15.yaml: ResNet18 from scratch, metric
# depth) at equal steps on 640x480 renders; what won is kept here (RESULTS.md "Learning levers").
# The 2026-12-15 recipe's own changes stay: no mask-only stage, depth and size losses weighted
# 1.0, warm-up + cosine learning rate. benchmarks/bench_learning.py runs it end to end.
# The "20-minute recipe": 1,000 steps of batch 8 are 20 minutes of a quiet 2-core machine.
# threads: 1, even on an idle 2-core machine: beside the loader worker (which decodes and reduces
# the 640x480 views) 1 torch thread trained 7.1 images/s where 2 threads trained 6.0 (2026-12-17,
# AMD EPYC); on more cores, threads: null takes one per core.
# fpc-train --config configs/train/cpu_small.yaml data.train=out/render_train data.val=out/render_val
output_dir: out/train_cpu_small
device: cpu
threads: 1
data:
  train: null
  val: null
  size: [160, 120]
  intrinsics: null   # each view: its own render's camera (manifest.json, intrinsics.txt, layout)
  workers: 1
  max_val_views: 100
  zoom: [1.0, 1.6]
model:
  backbone: mobilenet_v2
  depth: canonical
  pyramid_channels: 32
  segmentation_channels: 32
  dropout: 0.0
backbone_weights: imagenet
optim:
  batch_size: 8
  lr: 1.0e-3
  weight_decay: 3.0e-4
  grad_clip_norm: 10.0
  lr_schedule: cosine
  warmup_steps: 100
schedule:
  stage1_steps: 0
  stage2_steps: 1000
  log_every_steps: 10
  val_every_steps: 500
  ckpt_every_steps: 100
loss:
  weights:
    log_z: 1.0
    sizes_m: 1.0
  min_instance_area: 5
val:
  min_instance_area: 10
  num_hypotheses: 128
