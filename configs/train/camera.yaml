# The paper's CAMERA recipe (FastPoseCNN, Sec. "Implementation and Training"): batch 2, RAdam
# lr 1e-4, weight decay 3e-4, 50 epochs of the mask branch then 50 epochs of everything,
# ReduceLROnPlateau factor 0.25, an ImageNet-pretrained ResNet18 encoder; from the authors' code
# (the paper states neither): full 640x480 input and wide decoders (pyramid 256, segmentation 128).
# fpc-train --config configs/train/camera.yaml data.train=CAMERA/train data.val=CAMERA/val
output_dir: out/train_camera
device: auto
amp: bf16
data:
  train: null
  val: null
  size: [640, 480]
  intrinsics: null   # each view: its own render's camera (manifest.json, intrinsics.txt, layout)
  workers: 8
  max_val_views: 500
model:
  backbone: resnet18
  pyramid_channels: 256
  segmentation_channels: 128
  dropout: 0.2
backbone_weights: null   # e.g. resnet18-f37072fd.pth (torchvision's ImageNet weights)
optim:
  batch_size: 2
  lr: 1.0e-4
  weight_decay: 3.0e-4
  grad_clip_norm: 10.0
  plateau_factor: 0.25
  plateau_patience: 3
schedule:
  stage1_epochs: 50
  stage2_epochs: 50
  log_every_steps: 100
  val_every_steps: 10000
  ckpt_every_steps: 5000
