# The recipe of the checkpoint shipped until 2026-12-17 (now `git show 0bd3a36:fastposecnn/weights/fastposecnn_cpu.pt`), trained by this
# project from scratch (no pretrained encoder) on two CPU cores shared with other work, in about
# 3 h 30 min: 160x120 views of one datagen render (1,000 scenes, 10,000 views, seed 1000),
# validated on 100 views of another (seed 2000), batch 8, 1,500 mask-only steps then 10,000 of
# everything, warm-up + cosine learning rate, depth and size losses weighted 1.0; 1 torch thread
# (2 for the last 2,500 steps, alone on the machine).
# The horizon was changed three times by resuming (`fpc-train ... schedule.stage2_steps=N --resume`):
# started with 14,500 stage-two steps, cut to 5,000 at step 3,750 (the cosine's learning rate
# stepped from 9.5e-4 to 6.2e-4), extended to 7,500 at step 6,500 and to 10,000 at step 9,000
# (warm restarts from 1e-5 to 2.7e-4 and to 1.6e-4). Run from scratch, this file gives one cosine
# over 11,500 steps instead.
# See benchmarks/RESULTS.md ("Shipped checkpoint") for its log, curve and held-out scores, and
# scripts/ship_checkpoint.py.
# fpc-train --config configs/train/shipped_cpu_2026-12-15.yaml data.train=POOL data.val=HELDOUT
output_dir: out/train_shipped
device: cpu
threads: 1
data:
  train: null
  val: null
  size: [160, 120]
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
  warmup_steps: 300
  min_lr: 1.0e-5
schedule:
  stage1_steps: 1500
  stage2_steps: 10000
  log_every_steps: 50
  val_every_steps: 1000
  ckpt_every_steps: 250
loss:
  weights:
    log_z: 1.0
    sizes_m: 1.0
  min_instance_area: 5
val:
  min_instance_area: 10
  num_hypotheses: 128
