"""The ``warpwater`` command: argparse subcommands over the public API (no kernels here)."""

from __future__ import annotations

import argparse
import logging
import os
import re
import signal
import sys

from .parsers import add_plan_parser, add_render_parser
from .view_parser import add_view_parser


def _add_device(p: argparse.ArgumentParser):
    p.add_argument("--device", default=None, help="Warp device: cpu, cuda:0, ... (default: Warp's default)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="warpwater",
        description="Real-time-style water in NVIDIA Warp: waves, surfaces and USD output.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("demo", help="simulate the built-in sea scene into DIR/demo.usda (and render DIR/demo.png)",
                       description="Simulate the built-in default scene (an FFT ocean with fBm detail and floating "
                                   "bodies, a camera and a sun), write DIR/demo.usda and ray-trace DIR/demo.png.")
    p.add_argument("--out", default="warpwater_demo", metavar="DIR", help="output folder (default: %(default)s)")
    p.add_argument("--frames", type=int, default=48, help="number of frames (default: %(default)s)")
    p.add_argument("--fps", type=float, default=24.0, help="frames per second (default: %(default)s)")
    p.add_argument("--resolution", type=int, default=65, help="grid vertices per side (default: %(default)s)")
    p.add_argument("--no-bodies", action="store_true", help="leave out the floating crates, buoy and log")
    p.add_argument("--no-image", action="store_true", help="do not ray-trace DIR/demo.png of the first frame")
    p.add_argument("--image-size", type=int, nargs=2, default=(480, 270), metavar=("W", "H"),
                   help="size of demo.png (default: 480 270)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no first-run compile note")
    _add_device(p)

    p = sub.add_parser("simulate", help="run the waves of a USD scene and write an animated stage",
                       description="Read the water prims (warpwater:model) of SCENE and write their animation, "
                                   "with the scene's camera and sun, to OUT.")
    p.add_argument("scene", help="input stage (.usda/.usdc/.usd)")
    p.add_argument("--out", required=True, help="output stage (.usda/.usdc/.usd)")
    p.add_argument("--frames", type=int, default=48, help="number of frames (default: %(default)s)")
    p.add_argument("--fps", type=float, default=None, help="frames per second (default: the scene's)")
    p.add_argument("--start", type=float, default=0.0, help="simulation time of frame 0 [s] (default: 0)")
    p.add_argument("--water", default=None, metavar="PRIM", help="simulate only this water prim path")
    p.add_argument("--body", action="append", default=None, metavar="PRIM",
                   help="simulate only these rigid-body prims (repeatable; default: every UsdPhysics body)")
    p.add_argument("--resolution", type=int, default=None, help="override grid vertices per side")
    p.add_argument("--force", action="store_true", help="allow OUT to be SCENE itself (overwrites the input stage)")
    p.add_argument("--write", default=None, metavar="LIST",
                   help="what each water mesh gets per frame, comma-separated from points, normals, velocities, "
                        "foam (points always; default: points,normals,foam, foam where the model has it); only "
                        "that is computed")
    p.add_argument("--workers", type=int, default=1, metavar="K",
                   help="mesh the frames on K Ray workers into USD value clips: OUT plus the folder OUT.clips/ "
                        "beside it (chunks of frames of the water that is a function of t; bodies, dynamic layers "
                        "and spectral foam in one task); the same value at every time code as one process. "
                        "Needs Ray (pip install \"warpwater[distributed]\"). Default 1: one file, no Ray")
    p.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="join the Ray cluster at ADDR (host:port of its head) instead of starting a local Ray; "
                        "SCENE and OUT must be on a file system every node sees")
    p.add_argument("--chunk", type=int, default=None, metavar="FRAMES",
                   help="frames per clip chunk with --workers (default: max(8, frames / (3 K)))")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no first-run compile note")
    _add_device(p)

    add_render_parser(sub)
    add_plan_parser(sub)
    add_view_parser(sub)

    p = sub.add_parser("bench", help="time and error of each technique against its reference",
                       description="Benchmark every technique of an area: time (median after warm-up, device-"
                                   "synchronised) beside a baseline measured in the same run, and the error "
                                   "against a float64 reference.")
    p.add_argument("area", nargs="?", default=None,
                   help="area to run: waves, fft, ocean, bodies, flow, render, volume, threads (CPU: 1 vs all cores), dynamic (dynamic wave layer), worlds (batched worlds), foam (foam field and spray), view (browser viewer), all (default: all; "
                        "with --peer, none)")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the results as JSON")
    p.add_argument("--repeats", type=int, default=10, help="timed repeats per case (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="small sizes only (for smoke tests)")
    p.add_argument("--peer", default=None, choices=("blender",),
                   help="also time another tool in the same run: blender = its Ocean modifier (needs bpy; "
                        "skipped with a note without it)")
    p.add_argument("--peer-python", default=None, metavar="PATH",
                   help="interpreter that has the peer's module (bpy), e.g. a Python 3.11 venv's "
                        "(default: $WARPWATER_BPY_PYTHON, else this interpreter)")
    _add_device(p)
    return parser


def cmd_demo(args) -> int:
    import warpwater as ww

    out_dir = args.out
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise ww.WarpwaterError(f"--out {out_dir!r} exists and is not a folder")
    if not args.no_image:  # refuse an image too large for memory before minutes of simulation
        from warpwater.core import check_int
        from warpwater.render.frame_memory import check_frame_memory
        from warpwater.render.scene_adapter import DEFAULT_SUPERSAMPLE

        w, h = (check_int("--image-size", v, 1, 1 << 15) for v in args.image_size)
        check_frame_memory(w, h, DEFAULT_SUPERSAMPLE, args.device, name="--image-size")
    def make_scene():
        return ww.default_scene(resolution=args.resolution, bodies=not args.no_bodies)

    scene = make_scene()
    frame = None
    if not args.no_image:  # frame 0 on a second thread: on the CPU its kernels compile beside the simulation's
        from warpwater.cli.frame_ahead import FrameAhead
        from warpwater.core import resolve_device

        frame = FrameAhead(make_scene, 0.0, w, h, device=args.device)
        if resolve_device(args.device).is_cpu:
            frame.start()
    path = ww.simulate(scene, os.path.join(out_dir, "demo.usda"), frames=args.frames, fps=args.fps,
                       device=args.device, progress=not args.quiet)
    print(f"wrote {path} ({args.frames} frames at {args.fps:g} fps, {len(scene.bodies)} floating bodies)")
    if frame is not None:
        png = frame.save(os.path.join(out_dir, "demo.png"))
        print(f"wrote {png} (ray-traced frame 0, {DEFAULT_SUPERSAMPLE} x {DEFAULT_SUPERSAMPLE} rays a pixel)")
    return 0


def cmd_simulate(args) -> int:
    import warnings

    import warpwater as ww
    from warpwater.scene import check_write

    from warpwater.core import check_int

    write = None if args.write is None else check_write(args.write, name="--write")
    workers = check_int("--workers", args.workers, 1, 1024)
    if workers > 1 or args.ray_address is not None:
        return _simulate_parallel(args, write, workers)
    if args.chunk is not None:
        raise ww.WarpwaterError("--chunk splits the frames into value clips for --workers K > 1 (or --ray-address); "
                                "with one worker the output is one file")
    scene = ww.load_scene(args.scene, water_prim=args.water, body_prims=args.body)
    scene = ww.scene.with_overrides(scene, resolution=args.resolution)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = ww.simulate(scene, args.out, frames=args.frames, fps=args.fps, start_time=args.start,
                           device=args.device, progress=not args.quiet, overwrite=args.force, write=write)
    for w in caught:  # notes such as a body that sinks or is over no water, one line each
        print(f"warpwater simulate: note: {w.message}", file=sys.stderr)
    print(f"wrote {path} ({args.frames} frames, {len(scene.water)} water prim(s), {len(scene.bodies)} bodies)")
    return 0


def _simulate_parallel(args, write, workers: int) -> int:
    import warnings

    from warpwater.core import check_int
    from warpwater.scene_parallel import SceneSource, simulate_parallel

    chunk = None if args.chunk is None else check_int("--chunk", args.chunk, 1, 100_000)
    source = SceneSource(args.scene, args.water, None if args.body is None else tuple(args.body), args.resolution)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = simulate_parallel(source, args.out, frames=args.frames, fps=args.fps, start_time=args.start,
                                 device=args.device, progress=not args.quiet, overwrite=args.force, write=write,
                                 workers=workers, ray_address=args.ray_address, chunk=chunk)
    for w in caught:
        print(f"warpwater simulate: note: {w.message}", file=sys.stderr)
    print(f"wrote {path} and {os.path.splitext(path)[0]}.clips{os.sep} ({args.frames} frames, {workers} workers, value clips)")
    return 0


def cmd_bench(args) -> int:
    from warpwater.bench.runner import run_bench

    run_bench(args.area, device=args.device, json_path=args.json, repeats=args.repeats, quick=args.quick,
              peer=args.peer, peer_python=args.peer_python)
    return 0


def cmd_render(args) -> int:
    from warpwater.render.cli import cmd_render as run

    return run(args)


def cmd_plan(args) -> int:
    from warpwater.cli.plan_command import cmd_plan as run

    return run(args)


def cmd_view(args) -> int:
    from warpwater.view.cli import cmd_view as run

    return run(args)


COMMANDS = {"demo": cmd_demo, "simulate": cmd_simulate, "render": cmd_render, "bench": cmd_bench,
            "plan": cmd_plan, "view": cmd_view}


class Terminated(BaseException):
    """Raised by the SIGTERM handler of :func:`main`: like Ctrl-C, it unwinds the command, so every
    output being written removes its temporary file (:func:`warpwater.core.atomic_output`)."""


def _on_sigterm(signum, frame):
    raise Terminated()


_CPP_LOCATION = re.compile(r"Error in '[^']*' at line \d+ in file [^:]*: ?")
_CPP_NAMESPACE = re.compile(r"\b\w*pxrInternal_v\w*?__pxrReserved__::")
_CPP_SYMBOL = re.compile(r"(?:\s+matching)?\s+[^\s']*(?:pxrInternal_|\w::\w)[^\s']*")


def short_message(text: str, lines: int = 2, width: int = 400) -> str:
    """``text`` in at most ``lines`` lines of at most ``width`` characters, without the C++
    function names and source locations USD puts in its errors."""
    text = _CPP_SYMBOL.sub("", _CPP_NAMESPACE.sub("", _CPP_LOCATION.sub("", str(text))))
    rows = [" ".join(r.split()) for r in text.splitlines()]
    rows = [r for r in rows if r] or ["(no message)"]
    cut = len(rows) > lines
    rows = rows[:lines]
    rows = [r if len(r) <= width else r[:width - 3] + "..." for r in rows]
    if cut and not rows[-1].endswith("..."):
        rows[-1] += " ..."
    return "\n".join(rows)


def _run(command: str, args) -> int:
    """Run one command; every failure ends in a short message on stderr and an exit code:
    2 bad input or an unwritable output (WarpwaterError, OSError, out of memory), 130 Ctrl-C,
    143 SIGTERM, 1 any other error (Warp, USD; ``WARPWATER_TRACEBACK=1`` shows the traceback)."""
    def fail(text: str, code: int) -> int:
        print(f"warpwater {command}: {short_message(text)}", file=sys.stderr)
        return code

    try:  # importing Warp and the package takes a second or more: Ctrl-C may come here too
        import warp as wp

        import warpwater
        from warpwater.core import WarpwaterError

        wp.config.log_level = logging.WARNING  # keep the output to what the command says
        from warpwater import compile_note

        if getattr(args, "quiet", False):
            compile_note.disable()  # --quiet: errors only
        else:
            compile_note.enable()  # one line before the first kernel compile of a cold cache
        warpwater.load_all()  # every public name, as the commands expect
    except KeyboardInterrupt:
        return fail("interrupted", 130)
    except Terminated:
        return fail("terminated", 143)
    try:
        return COMMANDS[command](args)
    except WarpwaterError as exc:
        return fail(f"error: {exc}", 2)
    except KeyboardInterrupt:
        return fail("interrupted", 130)
    except Terminated:
        return fail("terminated", 143)
    except MemoryError:
        return fail("error: out of memory; choose smaller sizes (--resolution, --width, --height, --frames)", 2)
    except OSError as exc:
        from warpwater.core import _reason

        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        return fail(f"error: {_reason(exc)}{where}", 2)
    except Exception as exc:  # noqa: BLE001 (Warp's and USD's RuntimeErrors, and anything unforeseen)
        if os.environ.get("WARPWATER_TRACEBACK"):
            raise
        return fail(f"error: {type(exc).__name__}: {exc}", 1)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from warpwater import __version__

        print(f"warpwater {__version__}")
        return 0
    if args.command is None:
        parser.print_help()
        return 2
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        previous = None
    try:
        return _run(args.command, args)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
