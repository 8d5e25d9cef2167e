"""River example: load usd_assets/river_rocks.usda (flow-mapped water around rocks, floating crates),
render one frame to PNG and write the animated stage (water frames and drifting crate poses).

    python examples/river.py --out out/ [--frames 96] [--width 960 --height 540] [--device cuda:0]
"""

import argparse
import logging
import os

import numpy as np
import warp as wp

import warpwater
import warpwater.flow  # registers the "flow" wave model
from warpwater.render.scene_adapter import render_png

HERE = os.path.dirname(os.path.abspath(__file__))
ASSET = os.path.join(HERE, "..", "usd_assets", "river_rocks.usda")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="river_out", help="output folder")
    ap.add_argument("--frames", type=int, default=96)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--time", type=float, default=2.0, help="time of the rendered frame [s]")
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)
    wp.config.log_level = logging.WARNING
    os.makedirs(args.out, exist_ok=True)
    scene = warpwater.load_scene(ASSET)
    flow = scene.water[0].model.flow
    info = getattr(flow, "solve_info", None)
    if info is not None:
        print(f"flow field: {flow.resolution[0]}x{flow.resolution[1]} nodes, {info.iterations} SOR iterations, "
              f"residual {info.residual:.1e}, max speed {flow.max_speed():.2f} m/s")
    png = render_png(scene, args.time, os.path.join(args.out, "river.png"), width=args.width, height=args.height,
                     device=args.device)
    print("wrote", png)
    stage = warpwater.simulate(scene, os.path.join(args.out, "river.usda"), frames=args.frames, device=args.device)
    print("wrote", stage)
    # how far the crates drifted: their translate at the first and last frame
    from pxr import Usd, UsdGeom

    st = Usd.Stage.Open(stage)
    for spec in scene.bodies:
        prim = st.GetPrimAtPath(spec.prim_path)
        op = next(o for o in UsdGeom.Xformable(prim).GetOrderedXformOps() if o.GetOpName() == "xformOp:translate")
        a, b = np.array(op.Get(0.0)), np.array(op.Get(float(args.frames - 1)))
        print(f"{spec.prim_path}: drifted {np.linalg.norm((b - a)[[0, 2]]):.2f} m in "
              f"{(args.frames - 1) / scene.fps:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
