# FROZEN: the small CPU recipe as of 2026-12-15 (ResNet18 from scratch, metric depth), kept as the
# baseline of benchmarks/bench_levers.py; the current recipe is cpu_small.yaml.
# The small CPU recipe: about 20 minutes on two idle CPU cores at 160x120, batch 8, from scratch
# (no pretrained encoder). benchmarks/bench_learning.py runs it end to end on 10,000 freshly
# rendered views; benchmarks/bench_levers.py measured each change from the 2026-12-13 recipe
# (configs/train/cpu_small_2026-12-13.yaml) at the same 2,400 steps: what won is kept here
# (no mask-only stage, depth and size losses weighted 1.0, warm-up + cosine learning rate, a
# 10,000-view pool rather than 2,500). See README "What to expect from the CPU recipes".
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
  lr_schedule: cosine
  warmup_steps: 100
schedule:
  stage1_steps: 0
  stage2_steps: 2400
  log_every_steps: 10
  val_every_steps: 300
  ckpt_every_steps: 100
loss:
  weights:
    log_z: 1.0
    sizes_m: 1.0
  min_instance_area: 5
val:
  min_instance_area: 10
  num_hypotheses: 128
