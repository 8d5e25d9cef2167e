"""Measure pixel sparkle against supersampling (docs/rendering.md, "Supersampling").

    python examples/measure_supersample.py [--scene usd_assets/ocean_spectral.usda] [--width 320 --height 180]

Renders the scene at 1..K rays per pixel side (k x k rays per pixel, box-filtered) and compares
the displayed (ACES, sRGB) image with a ``--reference`` x ``--reference`` supersampled one:

* ``rms``: RMS of the display-value difference (0..1);
* ``sparkle``: fraction of pixels off by more than 0.1 in any channel (a glint that is there at
  one sample per pixel and not in the converged image: the "sparkle");
* ``flicker``: RMS of (I(t + 1/fps) - I(t)) - (R(t + 1/fps) - R(t)), the frame-to-frame change
  that the converged image does not have;
* ``ms``: wall time of one frame at that k (after a warm-up frame, kernels compiled).
"""

import argparse
import logging
import os
import sys
import time

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from warpwater.render.image import to_srgb8  # noqa: E402
from warpwater.render.scene_adapter import SceneRenderer  # noqa: E402

REPO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def frames(path, width, height, k, times, device):
    r = SceneRenderer.from_usd(path, width, height, device=device, supersample=k)
    r.render(times[0], buffers=False)  # warm-up (compiles on a cold cache)
    out, ms = [], []
    for t in times:
        t0 = time.perf_counter()
        rgb, _ = r.render(t, buffers=False)
        img = to_srgb8(rgb).numpy().astype(np.float64) / 255.0
        wp.synchronize_device(r.device)
        ms.append(1e3 * (time.perf_counter() - t0))
        out.append(img)
    return out, float(np.median(ms))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=os.path.join(REPO, "usd_assets", "ocean_spectral.usda"))
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=180)
    ap.add_argument("--max-k", type=int, default=3)
    ap.add_argument("--reference", type=int, default=4, help="k of the reference image (default 4: 16 rays)")
    ap.add_argument("--time", type=float, default=0.0)
    ap.add_argument("--fps", type=float, default=24.0)
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args(argv)
    wp.config.log_level = logging.WARNING
    times = [args.time, args.time + 1.0 / args.fps]
    ref, ref_ms = frames(args.scene, args.width, args.height, args.reference, times, args.device)
    dref = ref[1] - ref[0]
    print(f"{os.path.basename(args.scene)} {args.width}x{args.height} on {args.device}, reference "
          f"{args.reference}x{args.reference} ({ref_ms:.0f} ms/frame)")
    print("| rays per pixel | rms | sparkle (> 0.1) | flicker rms | ms / frame |")
    print("| --- | --- | --- | --- | --- |")
    for k in range(1, args.max_k + 1):
        img, ms = frames(args.scene, args.width, args.height, k, times, args.device)
        diff = np.abs(img[0] - ref[0])
        rms = float(np.sqrt(np.mean(diff ** 2)))
        sparkle = float(np.mean(diff.max(axis=2) > 0.1))
        flicker = float(np.sqrt(np.mean(((img[1] - img[0]) - dref) ** 2)))
        print(f"| {k}x{k} = {k * k} | {rms:.4f} | {sparkle:.2%} | {flicker:.4f} | {ms:.0f} |", flush=True)


if __name__ == "__main__":
    main()
