seed: 0
output_dir: /work/data/train_clutter
device: cpu
amp: bf16
deterministic: true
threads: 1
data:
  train: /work/data/pool
  val: /work/data/val_clutter
  size:
  - 160
  - 120
  crop: null
  zoom:
  - 1.0
  - 1.6
  intrinsics: null
  augment:
    brightness: 0.25
    contrast: 0.25
    saturation: 0.25
    hue_deg: 8.0
    blur_prob: 0.3
    blur_sigma_px:
    - 0.3
    - 1.2
    noise_prob: 0.5
    noise_std:
    - 2.0
    - 8.0
  workers: 1
  skip_bad: false
  max_train_views: null
  max_val_views: 100
model:
  backbone: mobilenet_v2
  num_classes: 7
  pyramid_channels: 32
  segmentation_channels: 32
  separable: true
  dropout: 0.0
  pad_multiple: 32
  depth: canonical
  canonical_focal_px: 150.0
backbone_weights: null
init_weights: fastposecnn/weights/fastposecnn_cpu.pt
optim:
  batch_size: 8
  lr: 0.0003
  weight_decay: 0.0003
  grad_clip_norm: 10.0
  lr_schedule: cosine
  warmup_steps: 100
  plateau_factor: 0.25
  plateau_patience: 3
  min_lr: 1.0e-07
divergence:
  loss_factor: 100.0
  window_steps: 50
  max_grad_norm: 1000000.0
schedule:
  stage1_epochs: 50.0
  stage2_epochs: 50.0
  stage1_steps: 0
  stage2_steps: 1200
  log_every_steps: 10
  val_every_steps: 500
  ckpt_every_steps: 100
  stop_at_step: null
loss:
  weights:
    mask_ce: 1.0
    mask_focal: 1.0
    quaternion: 0.1
    xy_voted: 0.01
    xy_dense: 0.1
    log_z: 1.0
    sizes_m: 1.0
  focal_alpha: 0.5
  focal_gamma: 2.0
  quaternion_eps: 0.1
  match_min_iou: 0.0
  unmatched_use_gt: true
  min_instance_area: 5
val:
  min_instance_area: 10
  num_hypotheses: 128
  metrics:
  - 3D25
  - 3D50
  - 5°5cm
  - 10°5cm
  - 10°10cm
  best_metric: mean
