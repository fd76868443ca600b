"""Deployment exports of a FastPoseCNN checkpoint: ONNX (`fpc-export`)."""
