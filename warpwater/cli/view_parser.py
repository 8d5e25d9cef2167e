"""Argument parser of the ``view`` subcommand (argparse only, importable without Warp)."""

from __future__ import annotations

import argparse


def add_view_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``view`` subcommand to an ``argparse`` subparsers object; returns its parser."""
    p = subparsers.add_parser(
        "view", help="look at a simulated stage (or a live simulation) in the browser",
        description="Serve a page showing STAGE's time-sampled water (normals, foam), floating bodies, scenery and "
                    "camera, with play/pause, a time slider and speed; with --live, simulate SCENE as it is "
                    "watched. Needs viser: pip install \"warpwater[view]\". Open the printed address in a browser; "
                    "Ctrl-C stops it.")
    p.add_argument("stage", help="simulated stage (.usda/.usdc/.usd), or with --live an authoring scene")
    p.add_argument("--port", type=int, default=8080, help="port to serve on; a busy one moves to the next free "
                                                          "one, with a note (default: %(default)s)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default: 127.0.0.1, this machine only; any other address lets other "
                        "machines see the stage, and the command says so)")
    p.add_argument("--live", action="store_true", help="simulate the scene as it is watched (waves, bodies, "
                                                       "dynamic layer) with a few controls")
    p.add_argument("--paused", action="store_true", help="start paused")
    p.add_argument("--water", default=None, metavar="PRIM", help="show only this water prim path")
    p.add_argument("--resolution", type=int, default=None, help="--live: override grid vertices per side")
    p.add_argument("--raytrace", action="store_true",
                   help="--live: also stream a ray-traced image of the stage's camera (CUDA devices)")
    p.add_argument("--device", default=None, help="Warp device: cpu, cuda:0, ... (default: Warp's default)")
    p.add_argument("--quiet", action="store_true", help="no first-run compile note")
    return p
