#!/usr/bin/env bash
# The GPU figures of docs/scale-out.md (issue 18): Ray's start-up on the GPU machine, the
# frame-parallel render on one GPU (one process vs K Ray workers sharing it, frames compared
# byte for byte), the 4K frame time the cost model projects from, and the batched-worlds
# steps/s. Results go to ${OUT:-scaleout_out}/ (summary.txt, JSON of the worlds bench).
#
# Usage (repository root, warp, ray and usd-core importable; e.g. unpacked site folders on
# PYTHONPATH): [PHASE=render|rest] [TESTS="pytest paths"] [AREAS="worlds foam"] bash examples/run_scaleout_gpu.sh [SCENE] [FRAMES]
set -u
out="${OUT:-scaleout_out}"
mkdir -p "$out"
scene="${1:-usd_assets/ocean_spectral.usda}"
frames="${2:-48}"
few=$((frames / 4))
fr="${FRAMES_DIR:-/tmp/ww_frames}"  # frames written outside $OUT
rm -rf "$fr"; mkdir -p "$fr"
sum="$out/summary.txt"
export PYTHONUNBUFFERED=1
{ nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
  python -c "import warp, ray; print('warp', warp.__version__, 'ray', ray.__version__)"; nproc; } >> "$sum" 2>&1

# wall time of a command in seconds (3 decimals), its output kept in $out/NAME.log
timed() {
  local name=$1; shift
  local t0 t1 rc
  t0=$EPOCHREALTIME
  "$@" > "$out/$name.log" 2>&1; rc=$?
  t1=$EPOCHREALTIME
  awk -v n="$name" -v a="$t0" -v b="$t1" -v rc="$rc" 'BEGIN { printf "%s: %.3f s (exit %d)\n", n, b - a, rc }' >> "$sum"
}

# Ray's own start and stop on this machine
python - >> "$sum" 2>&1 <<'EOF'
import logging, time, ray
for i in range(3):
    t0 = time.perf_counter()
    ray.init(num_cpus=4, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    t1 = time.perf_counter()
    gpus = ray.cluster_resources().get("GPU", 0)
    ray.shutdown()
    print(f"ray start {t1 - t0:.2f} s, shutdown {time.perf_counter() - t1:.2f} s, GPUs seen {gpus}")
EOF

phase="${PHASE:-all}"  # render | rest | all (one call of a GPU machine runs at most 10 min)
if [ "$phase" != rest ]; then
r="python -m warpwater render $scene --device cuda --width 1920 --height 1080 --quiet"
mkdir -p "$fr"/warm
timed warmup $r --out "$fr/warm/w.png" --frames 2       # compiles the CUDA kernels once
for n in "$few" "$frames"; do
  mkdir -p "$fr/s$n"; timed "serial_${n}" $r --out "$fr/s$n/f.png" --frames "$n"
done
mkdir -p "$fr/w4_$few"; timed "workers4_${few}" $r --out "$fr/w4_$few/f.png" --frames "$few" --workers 4  # fixed cost
for k in ${WORKERS:-2 4 8}; do  # K Ray workers sharing the one GPU (num_gpus 1/K each)
  mkdir -p "$fr/w${k}_$frames"; timed "workers${k}_${frames}" $r --out "$fr/w${k}_$frames/f.png" --frames "$frames" --workers "$k"
done
for k in ${WORKERS:-2 4 8}; do
  if (cd "$fr/s$frames" && md5sum f_*.png) | (cd "$fr/w${k}_$frames" && md5sum -c --quiet) > /dev/null 2>&1; then
    echo "workers $k: all $frames frames byte-identical to the serial render" >> "$sum"
  else
    echo "workers $k: frames DIFFER from the serial render" >> "$sum"
  fi
done
r4="python -m warpwater render $scene --device cuda --width 3840 --height 2160 --quiet"
for n in 4 16; do
  mkdir -p "$fr/u$n" "$fr/n$n"
  timed "uhd_png_$n" $r4 --out "$fr/u$n/f.png" --frames "$n"
  timed "uhd_npy_$n" $r4 --out "$fr/n$n/f.npy" --frames "$n"
done
mkdir -p "$fr/u4w"; timed uhd_png_16_workers4 $r4 --out "$fr/u4w/f.png" --frames 16 --workers 4
rm -rf "$fr"
fi
if [ "$phase" != render ]; then
# simulate --workers on this machine's CPU cores (a scaling figure the 2-core dev machine cannot give)
for k in ${SIM_WORKERS:-4 8}; do
  timed "simulate_clips_$k" python -m warpwater.bench.simulate_clips_bench --workers "$k" --frames 192 \
    --json "$out/simulate_clips_$k.json"
  tail -n 25 "$out/simulate_clips_$k.log" >> "$sum"
done
[ -n "${TESTS:-}" ] && timed cuda_tests python -m pytest -q -p no:cacheprovider $TESTS && tail -n 15 "$out/cuda_tests.log" >> "$sum"

for area in ${AREAS:-worlds}; do  # bench areas run on the GPU after the renders
  timed "bench_$area" python -m warpwater bench "$area" --device cuda:0 --json "$out/bench_$area.json"
  tail -n 40 "$out/bench_$area.log" >> "$sum"
done
fi
(cd "$out" && tar -czf "logs_$phase.tgz" ./*.log && rm -f ./*.log)  # few files come back from a GPU machine
cat "$sum"
