# The candidate for the next shipped checkpoint (issue 28, 2026-12-22): the shipped checkpoint
# (stage E, fastposecnn/weights/fastposecnn_cpu.pt) fine-tuned for 1,200 steps at 1 torch thread on
# a pool of clutter renders (configs/datagen/clutter.yaml: 5-30 varied distractors, textured tables,
# the training photos only, cameras 0.3-3 m away) beside default renders, so that it keeps what it
# knew. The pool (seeds 3100-3499, which no benchmark or validation set uses), made by
# scripts/make_clutter_pool.sh POOL:
#   clutter_camera  400 scenes x 2 views, seed 3100, CAMERA intrinsics
#   clutter_fx400   100 scenes x 2 views, seed 3200, camera.intrinsics=400,400,319.5,239.5
#   clutter_frames  150 scenes x 2 views, seed 3400, over 60 rendered sensor RGB-D frames
#                   (write_sensor_frames seed 3450): objects on the frames' support planes
#   default_camera  200 scenes x 2 views, seed 3300, datagen defaults
#   default_fx430    60 scenes x 2 views, seed 3350, camera.intrinsics=430,430,319.5,239.5
# (1,820 views; each view read with its own render's camera). Validation (in-process, best.pt):
# val_clutter, `--scenes 100 --views-per-scene 1 --seed 2100 --config configs/datagen/clutter.yaml`.
# Whether it ships is decided by benchmarks/shipped/SHIP_RULE_2026-12-22.md, written before the run.
# fpc-train --config configs/train/clutter_cpu.yaml data.train=POOL data.val=POOL_VAL/val_clutter
#   init_weights=fastposecnn/weights/fastposecnn_cpu.pt
output_dir: out/train_clutter
device: cpu
threads: 1
init_weights: null
data:
  train: null
  val: null
  size: [160, 120]
  intrinsics: null
  workers: 1
  max_val_views: 100
  zoom: [1.0, 1.6]
model:
  backbone: mobilenet_v2
  depth: canonical
  pyramid_channels: 32
  segmentation_channels: 32
  dropout: 0.0
optim:
  batch_size: 8
  lr: 3.0e-4
  weight_decay: 3.0e-4
  grad_clip_norm: 10.0
  lr_schedule: cosine
  warmup_steps: 100
schedule:
  stage1_steps: 0
  stage2_steps: 1200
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
