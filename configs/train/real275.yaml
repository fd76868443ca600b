# The field's REAL275 recipe on one GPU, in two runs of this file: (A) CAMERA train, then (B) CAMERA
# train + REAL train, started from A's best checkpoint (NOCS and SPD train on CAMERA and REAL
# together; the FastPoseCNN paper trains on CAMERA, then 50 more epochs on REAL train). The model
# is camera.yaml's (ResNet18, the authors' 256 / 128 decoder widths) with canonical depth, as the
# two datasets' cameras differ (fx 577.5 and 591.0); the GPU settings are gpu.yaml's (batch 8,
# bf16 autocast, lr 4e-4 for 4x the paper's batch). data.intrinsics null: every view is read with
# its own dataset's camera. Validation: CAMERA val only (never the REAL275 test set). B reads
# its pool uniformly (REAL is 1.5% of the views; NOCS and SPD draw CAMERA:REAL 3:1, which this
# reader does not); B's schedule is given on its command line. The README's "From the NOCS
# release to a REAL275 table" has the whole sequence.
# (A) fpc-train --config configs/train/real275.yaml data.train=NOCS/camera/train data.val=NOCS/camera/val
# (B) fpc-train --config configs/train/real275.yaml data.train=NOCS/pool_camera_real data.val=NOCS/camera/val \
#       init_weights=out/train_real275_camera/checkpoints/best.pt output_dir=out/train_real275 \
#       schedule.stage1_epochs=0 schedule.stage2_epochs=5
output_dir: out/train_real275_camera
device: cuda
amp: bf16
data:
  train: null
  val: null
  size: [640, 480]
  intrinsics: null
  workers: 8
  max_val_views: 500
model:
  backbone: resnet18
  pyramid_channels: 256
  segmentation_channels: 128
  dropout: 0.2
  depth: canonical
backbone_weights: null   # e.g. resnet18-f37072fd.pth (torchvision's ImageNet weights), run A only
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
  log_every_steps: 100
  val_every_steps: 10000
  ckpt_every_steps: 5000
