#!/usr/bin/env bash
# Every GPU figure in docs/performance.md in one run: `warpwater bench` per area on cuda:0 (each
# area beside its torch/cuFFT or float64 baseline, measured in the same run), then the CUDA-device
# half of the test suite. Results go to ${OUT:-gpu_out}/.
# Usage (repository root, warp importable): bash examples/run_gpu_benchmarks.sh [AREA ...]
set -u
out="${OUT:-gpu_out}"
mkdir -p "$out"
areas="${*:-fft ocean waves bodies flow render}"
{ nvidia-smi --query-gpu=name,driver_version --format=csv,noheader; python -c "import warp, torch; print('warp', warp.__version__, 'torch', torch.__version__)"; } > "$out/device.txt" 2>&1
for area in $areas; do
  timeout 240 python -m warpwater bench "$area" --device cuda:0 --repeats 20 --json "$out/bench_$area.json" \
    > "$out/bench_$area.txt" 2>&1 || echo "bench $area failed: $?" >> "$out/bench_$area.txt"
done
timeout 240 python -m warpwater.bench.fft_bench --device cuda:0 --tune --sizes 512 1024 > "$out/fft_tune.txt" 2>&1
timeout 300 python -m warpwater.bench.tables --device cuda:0 --out "$out/gpu_table.json" > "$out/tables.txt" 2>&1
timeout 200 python -m warpwater.bench.stability --device cuda:0 --out "$out/stability_gpu.md" > "$out/stability.txt" 2>&1
if python -c "import pytest" 2>/dev/null; then
  timeout "${TEST_TIMEOUT:-200}" python -m pytest -q -k "cuda" -p no:cacheprovider --continue-on-collection-errors tests \
    > "$out/pytest_cuda.txt" 2>&1
  echo "pytest exit $?" >> "$out/pytest_cuda.txt"
else
  echo "pytest not installed on this machine" > "$out/pytest_cuda.txt"
fi
