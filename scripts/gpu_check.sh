#!/usr/bin/env bash
# The GPU checks in one short run (about 10 minutes on one H100), for a machine with a CUDA GPU and
# this project set up with a CUDA build of torch in .venv. Prints every figure with the device:
#   1. pytest -m gpu                      (post-processing on CUDA equals the CPU path)
#   2. bench_inference 640x480 on cuda    (fp32 and bf16; stage split, post-processing share)
#   3. fpc-train throughput               (the paper's recipe and gpu.yaml, 30 steps each)
#   4. torchrun DDP                       (2 processes; gloo on CPU where only one GPU is present)
#   5. datagen render through the NVIDIA EGL driver (views/s at 640x480)
#   6. ONNX Runtime's CUDA (and TensorRT) provider against torch on the GPU, network only
#      (skipped where this onnxruntime has no such provider: the pinned one is CPU-only)
# Usage: bash scripts/gpu_check.sh [OUT_DIR]   (results also under OUT_DIR, default out/gpu_check)
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/gpu_check}
PY=${PY:-.venv/bin/python}
BIN=$(dirname "$PY")
export PYOPENGL_PLATFORM=egl PYTHONUNBUFFERED=1
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"

echo "== 1. pytest -m gpu"
$PY -m pytest -q -m gpu tests 2>&1 | tail -3 | tee "$OUT/pytest_gpu.txt"

echo "== 2. inference speed (640x480, cuda)"
for amp in none bf16; do
  $PY benchmarks/bench_inference.py --size 640x480 --device cuda --amp $amp --batch 1 --runs 50 --no-write \
    2>&1 | tail -14 | tee "$OUT/inference_$amp.txt"
done

echo "== 3. training throughput"
$PY -c "
import sys; sys.path.insert(0, '.')
from benchmarks.bench_learning import paper_recipe_throughput
print('paper recipe (camera.yaml, 640x480, batch 2, bf16):', round(paper_recipe_throughput(steps=30, device='cuda'), 1), 'images/s')
" 2>&1 | tail -1 | tee "$OUT/train_paper.txt"
$BIN/datagen render --scenes 8 --out "$OUT/views" --workers 4 --quiet
timeout 600 $BIN/fpc-train --config configs/train/gpu.yaml data.train="$OUT/views" output_dir="$OUT/train_gpu" \
  schedule.stage1_steps=5 schedule.stage2_steps=30 schedule.log_every_steps=5 data.workers=4 --force \
  2>&1 | tail -2 | tee "$OUT/train_gpu.txt"
$PY -c "
import csv; rows=[r for r in csv.DictReader(open('$OUT/train_gpu/log.csv')) if r['kind']=='train']
print('gpu.yaml (640x480, batch 8, bf16): median', sorted(float(r['images_per_s']) for r in rows[2:])[len(rows[2:])//2], 'images/s')
" | tee -a "$OUT/train_gpu.txt"

echo "== 4. torchrun DDP (2 processes)"
timeout 600 $BIN/torchrun --nproc_per_node 2 "$BIN/fpc-train" --config configs/train/cpu_small.yaml \
  data.train="$OUT/views" output_dir="$OUT/train_ddp" device=cpu schedule.stage1_steps=2 \
  schedule.stage2_steps=4 data.workers=0 --force 2>&1 | tail -2 | tee "$OUT/ddp.txt"

echo "== 5. datagen through the NVIDIA EGL"
$PY benchmarks/bench_render.py --scenes 16 --size 640x480 --no-write 2>&1 | tail -6 | tee "$OUT/render.txt"
echo "== 6. ONNX Runtime's GPU providers (network only; fpc-export of the shipped checkpoint)"
if $PY -c "import onnxruntime as o, sys; sys.exit('CUDAExecutionProvider' not in o.get_available_providers())"; then
  $BIN/fpc-export fastposecnn/weights/fastposecnn_cpu.pt --out "$OUT/fastposecnn_cpu.onnx" --force 2>&1 | tail -1
  for provider in cuda tensorrt; do
    for size in 160x120 640x480; do
      $PY benchmarks/bench_onnx.py --onnx "$OUT/fastposecnn_cpu.onnx" --provider $provider --size $size \
        --batches 1 8 --runs 50 2>&1 | tail -7 | tee "$OUT/onnx_${provider}_$size.txt"
    done
  done
else
  echo "skipped: onnxruntime has no CUDAExecutionProvider here (install onnxruntime-gpu)" | tee "$OUT/onnx_cuda.txt"
fi
echo "gpu_check: done -> $OUT"
