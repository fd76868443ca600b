# A single-GPU (or torchrun multi-GPU) recipe for this project's renders: 640x480, batch 8,
# bf16 autocast, the thin decoders of the default model, fewer epochs on a rendered set.
# fpc-train --config configs/train/gpu.yaml data.train=out/render_train data.val=out/render_val
# torchrun --nproc_per_node 4 $(which fpc-train) --config configs/train/gpu.yaml ...
output_dir: out/train_gpu
device: cuda
amp: bf16
data:
  train: null
  val: null
  size: [640, 480]
  intrinsics: null   # each view: its own render's camera (manifest.json, intrinsics.txt, layout)
  workers: 8
  max_val_views: 300
optim:
  batch_size: 8
  lr: 4.0e-4
  weight_decay: 3.0e-4
  grad_clip_norm: 10.0
  plateau_factor: 0.25
  plateau_patience: 3
schedule:
  stage1_epochs: 5
  stage2_epochs: 20
  log_every_steps: 50
  val_every_steps: 2000
  ckpt_every_steps: 1000
