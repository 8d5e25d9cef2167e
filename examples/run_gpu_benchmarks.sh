#!/usr/bin/env bash
# Every GPU figure in docs/performance.md: `warpwater bench` per area on cuda:0 (each area beside
# its torch/cuFFT or float64 baseline, measured in the same run), the tile-FFT tuning sweep, the
# planner's cost table, the stability report and the CUDA half of the test suite.
# Results go to ${RESULTS:-${OUT:-gpu_out}}/.
#
# Usage (repository root, warp importable):
#   bash examples/run_gpu_benchmarks.sh [bench|rest|all|profile|sweep] [AREA ...]
#     bench: the bench areas (default: fft ocean bodies render waves flow); rest: tuning, tables,
#     stability, CUDA tests; all: both; profile: the render bench and examples/profile_render.py;
#     sweep: examples/gpu_sweep.py, then profile and the CUDA tests (fit the planner table from
#     bench_render.json elsewhere: python -m warpwater.bench.tables --rows ... --measure-on cpu).
# Environment: BUDGET (seconds for the whole call, default 560; each step gets what is left),
# SKIP (step names not to run, e.g. "profile_render"), SWEEP_ARGS (extra gpu_sweep.py arguments,
# e.g. "--only ssr"), KCACHE (a folder from examples/precompile_cuda.py: its CUBINs are copied into Warp's kernel
# cache and CUBIN output is selected, so nothing compiles on the GPU machine), BUNDLE (a .tgz path:
# every result file packed into it at the end, for transfers that take few files).
set -u
phase="${1:-all}"; shift || true
out="${RESULTS:-${OUT:-gpu_out}}"
mkdir -p "$out"
deadline=$((SECONDS + ${BUDGET:-560}))
export PYTHONUNBUFFERED=1

if [ -n "${KCACHE:-}" ] && [ -d "$KCACHE" ]; then
  ver=$(python -c "import warp; print(warp.__version__)")
  mkdir -p "$HOME/.cache/warp/$ver" && cp -rn "$KCACHE"/* "$HOME/.cache/warp/$ver/"
  site=$(mktemp -d)
  echo "import warp.config; warp.config.cuda_output = 'cubin'" > "$site/sitecustomize.py"
  export PYTHONPATH="$site${PYTHONPATH:+:$PYTHONPATH}"
  echo "kernel cache seeded from $KCACHE ($(ls "$KCACHE" | wc -l) modules), cuda_output=cubin" >> "$out/device.txt"
fi

# step NAME MAX_SECONDS COMMAND...: run with the smaller of MAX_SECONDS and the time left
step() {
  local name=$1 max=$2; shift 2
  case " ${SKIP:-} " in *" $name "*) echo "$name: skipped (SKIP)" >> "$out/steps.txt"; return;; esac
  local left=$((deadline - SECONDS))
  local t=$((max < left ? max : left))
  if [ "$t" -le 5 ]; then echo "$name: skipped, out of time" >> "$out/steps.txt"; return; fi
  local t0=$SECONDS
  timeout "$t" "$@" > "$out/$name.txt" 2>&1
  echo "$name: exit $? in $((SECONDS - t0)) s (limit $t s)" >> "$out/steps.txt"
}

{ nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
  python -c "import warp, torch; print('warp', warp.__version__, 'torch', torch.__version__)"; } >> "$out/device.txt" 2>&1

if [ "$phase" = sweep ]; then
  # shellcheck disable=SC2086
  step gpu_sweep 150 python examples/gpu_sweep.py --device cuda:0 --json "$out/gpu_sweep.json" ${SWEEP_ARGS:-}
fi
if [ "$phase" = profile ] || [ "$phase" = sweep ]; then
  step bench_render 300 python -m warpwater bench render --device cuda:0 --repeats 20 --json "$out/bench_render.json"
  step profile_render 120 python examples/profile_render.py --device cuda:0 --width 1920 --height 1080
fi
if [ "$phase" = bench ] || [ "$phase" = all ]; then
  areas="${*:-fft ocean bodies render waves flow}"
  for area in $areas; do
    step "bench_$area" 240 python -m warpwater bench "$area" --device cuda:0 --repeats 20 --json "$out/bench_$area.json"
  done
fi
if [ "$phase" = sweep ]; then
  step pytest_cuda 180 python -m pytest -q -k "cuda" -p no:cacheprovider --continue-on-collection-errors -n 6 tests
fi
if [ "$phase" = rest ] || [ "$phase" = all ]; then
  step profile_render 120 python examples/profile_render.py --device cuda:0 --width 1920 --height 1080
  step fft_tune 150 python -m warpwater.bench.fft_bench --device cuda:0 --tune --sizes 128 256 512 1024
  step tables 200 python -m warpwater.bench.tables --device cuda:0 --out "$out/gpu_table.json" \
    $(ls "$out"/bench_waves.json "$out"/bench_ocean.json "$out"/bench_bodies.json "$out"/bench_render.json \
      2>/dev/null | sed '1s/^/--rows /')
  step stability 200 python -m warpwater.bench.stability --device cuda:0 --out "$out/stability_gpu.md"
  if python -c "import pytest" 2>/dev/null; then
    step pytest_cuda 300 python -m pytest -q -k "cuda" -p no:cacheprovider --continue-on-collection-errors -n 6 tests
  else
    echo "pytest not installed on this machine" > "$out/pytest_cuda.txt"
  fi
fi
cat "$out/steps.txt"
if [ -n "${BUNDLE:-}" ]; then tar -czf "$BUNDLE" -C "$out" . && echo "results packed into $BUNDLE"; fi
