# The recipe of the shipped checkpoint (fastposecnn/weights/fastposecnn_cpu.pt, 2026-12-17),
# trained by this project on two CPU cores (mostly shared with other work), 1 torch thread, in
# five stages:
#  A. `fpc-train --config configs/train/cpu_small.yaml data.train=TRAIN data.val=VAL
#     data.max_train_views=1000 schedule.stage2_steps=800 schedule.val_every_steps=400
#     data.max_val_views=100 threads=1`: MobileNetV2 from the packaged ImageNet weights,
#     canonical depth, zoom [1, 1.6], 800 steps (TRAIN: `datagen render --scenes 250 --size
#     640x480 --seed 1000`, its first 1,000 views; VAL: `--scenes 20 --seed 2000`);
#  B. 3,500 steps from stage A's best.pt with this file's settings except data.intrinsics:
#     camera, optim.lr: 5.0e-4, schedule.stage2_steps: 3500, on POOL_B, a folder of symlinks
#     (fpc-train reads every view below data.train) to three 640x480 renders at CAMERA's
#     intrinsics: TRAIN above; `datagen render --scenes 100 --seed 1300 --backgrounds PHOTOS`
#     (13 images of scikit-image and matplotlib that no benchmark uses: ihc, retina, color,
#     microaneurysms, moon, page, text, cell, clock_motion, chessboard_RGB, phantom, logo,
#     Minduka_Present_Blue_Pack); `datagen render --scenes 100 --seed 1500 --backgrounds FRAMES`
#     (FRAMES: datagen.testing.sensor_frames.write_sensor_frames(FRAMES, 60, CAMERA, seed=1400,
#     captures=3)). Run as 2,000 steps, then extended by `--resume schedule.stage2_steps=3500`
#     (a warm restart of the cosine). This was the checkpoint shipped at 16:00 UTC that day;
#  C. 1,500 steps from stage B's last.pt (init_weights) with this file's settings except
#     optim.lr: 2.5e-4, on POOL_C = POOL_B plus two renders at shorter focal lengths,
#     `datagen render --scenes 50 --size 640x480 --seed 1700 camera.intrinsics=430,430,319.5,239.5`
#     and `--scenes 50 --seed 1750 --backgrounds PHOTOS camera.intrinsics=500,500,319.5,239.5`
#     (4,050 views; data.intrinsics null: each view is read with its own render's camera). This
#     was the checkpoint shipped at 18:00 UTC that day;
#  D. 1,500 steps from stage C's last.pt with this file's settings except optim.lr: 2.0e-4, on
#     POOL_D = POOL_C plus `datagen render --scenes 60 --size 640x480 --seed 1800
#     camera.intrinsics=400,400,319.5,239.5` and `--scenes 40 --seed 1850 --backgrounds PHOTOS
#     camera.intrinsics=360,360,319.5,239.5` (5,050 views); zoom [1, 1.6] then covers fx 360-924
#     at 640x480;
#  E. this file: 1,500 more steps from stage D's last.pt on POOL_D (a warm restart of the cosine
#     at a lower peak).
# A sixth stage (1,500 steps from E's last.pt, optim.lr: 1.0e-4, same pool) was trained and not
# shipped: the rule set before it ran shipped it only if its last validation 3D25 beat E's 55.5,
# and it ended at 54.5 (2026-12-17 23:25 UTC).
# Views are reduced to 160x120 by fpc-infer's preprocessing (after zoom). See
# benchmarks/RESULTS.md ("Shipped checkpoint", "Held-out conditions") for its log, curve and
# held-out scores, and scripts/ship_checkpoint.py.
# fpc-train --config configs/train/shipped_cpu.yaml data.train=POOL_D data.val=VAL init_weights=STAGE_D/checkpoints/last.pt
output_dir: out/train_shipped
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
  lr: 1.5e-4
  weight_decay: 3.0e-4
  grad_clip_norm: 10.0
  lr_schedule: cosine
  warmup_steps: 50
schedule:
  stage1_steps: 0
  stage2_steps: 1500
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
