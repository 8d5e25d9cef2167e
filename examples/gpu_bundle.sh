#!/usr/bin/env bash
# Pack what an offline GPU machine needs to run warpwater's benchmarks into two folders of at most
# ~55 MB each (for transfers with a size limit): Warp itself (from a warp-lang wheel, without its
# examples and tests, xz-compressed and split) and warpwater's kernels precompiled for one CUDA
# architecture (examples/precompile_cuda.py), so nothing is downloaded or compiled over there.
#
#   bash examples/gpu_bundle.sh WHEEL [ARCH]        # -> .gpu/s1, .gpu/s2 (ARCH default 90)
#
# On the GPU machine (both folders copied into one, say /root/wk, beside the repository):
#   mkdir -p /root/site && cat /root/wk/sp00 /root/wk/sp01 | xz -d | tar -x -C /root/site
#   tar -xJf /root/wk/kc.tar.xz -C /root/wk
#   export PYTHONPATH=/root/site:$PWD
#   KCACHE=/root/wk/kcache bash examples/run_gpu_benchmarks.sh all
set -euo pipefail
wheel=${1:?usage: gpu_bundle.sh WHEEL [ARCH]}
arch=${2:-90}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/site"
(cd "$tmp/site" && unzip -q "$(realpath "$wheel")" && rm -rf warp/examples warp/tests)
tar -C "$tmp/site" -cf - . | xz -T0 -7 > "$tmp/site.tar.xz"
python examples/precompile_cuda.py --arch "$arch" --out .gpu/kcache --incremental
rm -rf .gpu/s1 .gpu/s2 && mkdir -p .gpu/s1 .gpu/s2
split -b 50500000 -d -a 2 "$tmp/site.tar.xz" "$tmp/sp"
parts=$(ls "$tmp"/sp* | wc -l)
[ "$parts" -le 2 ] || { echo "the compressed wheel needs $parts parts; raise the split size" >&2; exit 1; }
mv "$tmp/sp00" .gpu/s1/
[ -f "$tmp/sp01" ] && mv "$tmp/sp01" .gpu/s2/
tar -C .gpu -cf - --exclude='*.cu' kcache | xz -T0 -6 > .gpu/s2/kc.tar.xz
du -sh .gpu/s1 .gpu/s2
