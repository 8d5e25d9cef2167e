"""``warpwater render``: ray-trace a USD scene to PNG / EXR / HDR / NPY images.

The parser (:func:`add_render_parser`, re-exported here) lives in :mod:`warpwater.cli.parsers`,
which imports no Warp, so ``--help`` is instant; ``warpwater.cli.main`` runs :func:`cmd_render`.
"""

from __future__ import annotations

import os
import sys
import warnings

from ..cli.parsers import (  # noqa: F401 (re-exported: the parser lives where Warp is not needed)
    CAUSTICS_CHOICES,
    FRESNEL_CHOICES,
    REFLECTION_CHOICES,
    REFRACTION_CHOICES,
    SPECULAR_CHOICES,
    TONEMAP_CHOICES,
    add_render_parser,
)


def frame_passes(renderer, reflections: str = "raytrace", refraction: str = "raytrace", caustics: str = "none"):
    """The post-passes of a :class:`~warpwater.render.scene_adapter.SceneRenderer` for the CLI
    choices (caustics first, so the screen-space passes see the caustic floor)."""
    from ..core import check_choice

    check_choice("--reflections", reflections, REFLECTION_CHOICES)
    check_choice("--refraction", refraction, REFRACTION_CHOICES)
    check_choice("--caustics", caustics, CAUSTICS_CHOICES)
    passes = []
    if caustics != "none":
        from .caustics import CausticsMap, CausticsTexture

        if caustics == "texture":
            passes.append(CausticsTexture(device=renderer.device))
        else:
            import numpy as np

            lo, hi = renderer._bounds()  # the water's extent, at most 40 m around its centre
            centre = 0.5 * (lo + hi)
            half = np.minimum(0.5 * (hi - lo), 20.0).clip(0.5)
            ys = [m.mesh.points.numpy()[:, 1].min() for m in renderer.render_scene.meshes]
            level = float(centre[1])
            depth = level - min(ys) if ys and min(ys) < level else 1.0
            passes.append(CausticsMap((float(centre[0] - half[0]), float(centre[2] - half[2])),
                                      (float(2 * half[0]), float(2 * half[2])), resolution=256, rays=512,
                                      floor_depth=depth, emit_height=level + 2.0, device=renderer.device))
    if refraction == "screen":
        from .refraction_ss import ScreenSpaceRefraction

        passes.append(ScreenSpaceRefraction())
    if reflections != "raytrace":
        from .hybrid import ReflectionPass

        passes.append(ReflectionPass(reflections))
    return passes


def frame_path(path: str, index: int, frames: int) -> str:
    """``path`` itself for a single frame, else ``stem_{index:04d}.ext``."""
    if frames == 1:
        return path
    stem, ext = os.path.splitext(path)
    return f"{stem}_{index:04d}{ext}"


def cli_water_optics(args):
    """The :class:`~warpwater.io.water_optics.WaterOptics` of ``--water-optics``, ``--absorption``
    and ``--scattering`` (None if none is given); bad values raise WarpwaterError naming the flag."""
    from ..io.water_optics import WaterOptics, check_optics

    preset = getattr(args, "water_optics", None)
    absorption = getattr(args, "absorption", None)
    scattering = getattr(args, "scattering", None)
    if preset is None and absorption is None and scattering is None:
        return None
    optics = WaterOptics.__new__(WaterOptics)
    optics.preset, optics.ior, optics.phase_g = preset, None, None
    optics.absorption = None if absorption is None else tuple(absorption)
    optics.scattering = None if scattering is None else tuple(scattering)
    return check_optics(optics, {"preset": "--water-optics", "absorption": "--absorption",
                                 "scattering": "--scattering"})


def render_options(args) -> dict:
    """The checked options of ``warpwater render`` that shape a frame, as a plain (picklable, JSON)
    dict; bad values raise WarpwaterError naming the flag. Everything that can be checked before
    rendering is (sizes, frame count, output extension and folder, memory, the scene file)."""
    from ..core import WarpwaterError, check_finite, check_int, check_output_path, check_positive, resolve_device
    from .frame_memory import check_frame_memory
    from .image import check_output_extension
    from .scene_adapter import DEFAULT_SUPERSAMPLE

    o = {"width": check_int("--width", args.width, 1, 1 << 15),
         "height": check_int("--height", args.height, 1, 1 << 15),
         "frames": check_int("--frames", args.frames, 1, 100000),
         "time": float(check_finite("--time", args.time)),
         "exposure": float(check_positive("--exposure", args.exposure)),
         "max_bounces": check_int("--max-bounces", args.max_bounces, 0, 7),
         "supersample": check_int("--supersample", getattr(args, "supersample", DEFAULT_SUPERSAMPLE), 1, 16),
         "fps": None if args.fps is None else float(check_positive("--fps", args.fps)),
         "fresnel": args.fresnel, "specular": args.specular, "tonemap": args.tonemap, "water": args.water,
         "reflections": getattr(args, "reflections", "raytrace"), "refraction": getattr(args, "refraction", "raytrace"),
         "caustics": getattr(args, "caustics", "none"), "device": args.device}
    out = os.fspath(args.out)
    check_output_extension(out, "--out")
    check_output_path("--out", frame_path(out, 0, o["frames"]))
    optics = cli_water_optics(args)  # checked here, rebuilt from the flags where the renderer is made
    o["water_optics"] = getattr(args, "water_optics", None)
    o["absorption"] = None if optics is None else getattr(optics, "absorption", None)
    o["scattering"] = None if optics is None else getattr(optics, "scattering", None)
    o["volume"] = getattr(args, "volume", None)
    o["volume_steps"] = None if getattr(args, "volume_steps", None) is None else \
        check_int("--volume-steps", args.volume_steps, 1, 1024)
    o["volume_resolution"] = None if getattr(args, "volume_resolution", None) is None else \
        check_int("--volume-resolution", args.volume_resolution, 1, 16)
    passes = (o["reflections"], o["refraction"], o["caustics"]) != ("raytrace", "raytrace", "none")
    device = resolve_device(args.device)
    check_frame_memory(o["width"], o["height"], o["supersample"], device, passes=passes, name="--width/--height")
    o["device_type"] = "cpu" if device.is_cpu else "cuda"  # frames are bitwise the same on one device type
    if not os.path.isfile(args.scene):
        what = "is a folder, not a USD file" if os.path.isdir(args.scene) else "does not exist"
        raise WarpwaterError(f"scene {args.scene!r} {what}")
    return o


def build_renderer(scene: str, o: dict, device=None):
    """(SceneRenderer with its frame passes, notes to print) for the options ``o`` of
    :func:`render_options`; ``device`` overrides ``o["device"]`` (a Ray worker's own GPU)."""
    import argparse

    from .scene_adapter import SceneRenderer

    flags = argparse.Namespace(water_optics=o["water_optics"], absorption=o["absorption"], scattering=o["scattering"])
    volume = {k: o[k] for k in ("volume", "volume_steps", "volume_resolution") if o[k] is not None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        renderer = SceneRenderer.from_usd(scene, o["width"], o["height"], device=device or o["device"],
                                          water_prim=o["water"], fresnel=o["fresnel"], specular=o["specular"],
                                          max_bounces=o["max_bounces"], supersample=o["supersample"],
                                          water_optics=cli_water_optics(flags), **volume)
    renderer.passes = frame_passes(renderer, o["reflections"], o["refraction"], o["caustics"])
    notes = list(renderer.notes or [str(w.message) for w in caught])
    if renderer.optics_note:
        notes.append(renderer.optics_note)
    return renderer, notes


def frame_fps(renderer, o: dict) -> float:
    """Frames per second of the job: ``--fps`` or the stage's timeCodesPerSecond."""
    return o["fps"] if o["fps"] is not None else float(renderer.scene.fps)


def render_frame(renderer, o: dict, k: int, target: str) -> None:
    """Render frame ``k`` (time ``--time`` + k / fps) and write it atomically to ``target``; a
    pure function of (scene, k, options) for every option but ``--caustics raytrace``."""
    from .image import save_output

    rgb, _ = renderer.render(o["time"] + k / frame_fps(renderer, o), buffers=False)
    save_output(target, rgb, exposure=o["exposure"], tonemap=o["tonemap"], name="--out")


def frame_clock(renderer, o: dict, resumed: bool = False, flag: str = "--resume"):
    """The :class:`~warpwater.render.frame_history.FrameClock` of a job's renderer; refuses a
    scene whose water never forgets its state (a dynamic-wave layer) where frames are rendered out
    of order (``resumed``: a ``--resume`` that skips frames; ``flag`` names the option)."""
    from ..core import WarpwaterError
    from .frame_history import FrameClock

    clock = FrameClock(renderer, o["time"], frame_fps(renderer, o))
    if clock.history is None and resumed:
        raise WarpwaterError(f"{flag}: the scene's water carries state over every frame before it (a dynamic-wave "
                             "layer), so its frames can only be rendered in order, by one process; simulate the "
                             "scene first (warpwater simulate) and render the simulated stage, whose water is "
                             "played back")
    return clock


STATEFUL_OPTIONS = {"caustics": "raytrace"}
"""Options whose frame k depends on the frames before it: ``--caustics raytrace`` blends its
caustics map over the frames (and jitters its rays by the frame count), so its frames can only
be rendered in order, by one process."""


def check_workers(args, o: dict) -> int:
    """``--workers`` (1..1024) and its combinations with ``--ray-address``, ``--resume`` and the
    :data:`STATEFUL_OPTIONS`; raises WarpwaterError naming the flag."""
    from ..core import WarpwaterError, check_int

    workers = check_int("--workers", getattr(args, "workers", 1), 1, 1024)
    address = getattr(args, "ray_address", None)
    if address is not None and not str(address).strip():
        raise WarpwaterError("--ray-address is empty; give host:port of the cluster's head (or leave it out)")
    resume = bool(getattr(args, "resume", False))
    if workers > 1 or address is not None or resume:
        for key, value in STATEFUL_OPTIONS.items():
            if o[key] == value:
                flag = "--resume" if workers == 1 and address is None else "--workers"
                raise WarpwaterError(f"--{key} {value} blends its map over the frames in order (frame k depends on "
                                     f"frames 0..k-1), so it cannot be used with {flag}; render all frames in one "
                                     f"process (--workers 1, no --ray-address or --resume), or use --caustics texture")
    return workers


def cmd_render(args) -> int:
    """Run ``warpwater render``; bad input raises :class:`warpwater.core.WarpwaterError`.

    Everything that can be checked before rendering is, so a bad command writes no file at all;
    each image is written atomically. ``--workers K`` > 1 (or ``--ray-address``) renders the
    frames on Ray (:mod:`warpwater.render.distributed`); ``--resume`` keeps the frames written
    (:mod:`warpwater.render.frame_job`).
    """
    import warp as wp

    from .frame_job import start_job

    o = render_options(args)
    workers = check_workers(args, o)
    distributed = workers > 1 or getattr(args, "ray_address", None) is not None
    out = os.fspath(args.out)
    frames = o["frames"]
    targets = [frame_path(out, k, frames) for k in range(frames)]
    if distributed:
        from .distributed import check_address, check_ray

        check_ray(f"--workers {workers}" if workers > 1 else "--ray-address")  # Ray missing, or nothing at --ray-address: said before any file is written
        if getattr(args, "ray_address", None) is not None:
            check_address(args.ray_address)
    resume = bool(getattr(args, "resume", False))
    shaping = {k: v for k, v in o.items() if k != "device"}  # the device type is kept, not cuda:0 / cuda:1
    pending = start_job(out, args.scene, shaping, targets, resume, write=resume or distributed)
    skipped = frames - len(pending)
    if resume and skipped and not args.quiet:
        print(f"warpwater render: note: --resume: {skipped} of {frames} frames already written, "
              f"{len(pending)} to render", file=sys.stderr)
    if distributed:
        from .distributed import render_on_ray

        fps = render_on_ray(args.scene, o, targets, pending, workers, address=getattr(args, "ray_address", None),
                            quiet=args.quiet, name=os.path.basename(out))
    else:
        fps = _render_serial(args.scene, o, targets, pending, args.quiet, os.path.basename(out))
    if fps is None:
        fps = o["fps"]
    what = targets[0] if frames == 1 else f"{targets[0]} .. {targets[-1]} ({frames} frames" + \
        ("" if fps is None else f" at {fps:g} fps") + ")"
    if skipped:
        what += f"; {skipped} kept from before"
    wp.synchronize()
    print(f"wrote {what} ({o['width']}x{o['height']})")
    return 0


def _render_serial(scene: str, o: dict, targets: list[str], pending: list[int], quiet: bool, name: str):
    """Render the ``pending`` frames in this process, in order; returns the fps (None if none)."""
    if not pending:
        return None
    renderer, notes = build_renderer(scene, o)
    if not quiet:
        for note in notes:
            print(f"warpwater render: note: {note}", file=sys.stderr)
    clock = frame_clock(renderer, o, resumed=len(pending) < len(targets))
    from tqdm import tqdm

    bar = tqdm(total=len(targets), initial=len(targets) - len(pending), desc=f"render {name}", unit="frame",
               disable=quiet or len(targets) == 1, leave=False)
    for k in pending:
        clock.prepare(k)  # the water's state of frame k (frame_history.py): nothing when in order
        render_frame(renderer, o, k, targets[k])
        clock.done(k)
        bar.update(1)
    bar.close()
    return frame_fps(renderer, o)
