# Small, fast data for a CPU demo or quick training: 320x240 (CAMERA intrinsics scaled), five
# views per scene.
image: {width: 320, height: 240}
scene:
  views: 5
