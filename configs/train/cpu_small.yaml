# The small CPU recipe: about 20 minutes on two CPU cores at 160x120, batch 8, on a few thousand
# rendered views (benchmarks/bench_learning.py runs it end to end on 2500 views):
# 600 steps of the mask branch alone, then 1400 steps of the whole model; no pretrained encoder.
# threads: null (one per core) suits an idle machine; where other jobs share the cores, threads: 1
# is faster (two torch threads on a shared pair of cores slow down 2-10x).
# fpc-train --config configs/train/cpu_small.yaml data.train=out/render_train data.val=out/render_val
output_dir: out/train_cpu_small
device: cpu
threads: null
data:
  train: null
  val: null
  size: [160, 120]
  intrinsics: camera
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
  stage1_steps: 600
  stage2_steps: 1400
  log_every_steps: 10
  val_every_steps: 300
  ckpt_every_steps: 100
loss:
  min_instance_area: 5
val:
  min_instance_area: 10
  num_hypotheses: 128
