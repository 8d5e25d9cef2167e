"""``warpwater render``: ray-trace a USD scene to PNG / EXR / NPY images (argparse glue only).

The lead's ``warpwater.cli.main`` registers it with::

    from warpwater.render.cli import add_render_parser, cmd_render
    add_render_parser(sub)             # sub = parser.add_subparsers(...)
    COMMANDS["render"] = cmd_render
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

FRESNEL_CHOICES = ("exact", "schlick")
SPECULAR_CHOICES = ("ggx", "blinn_phong", "none")
TONEMAP_CHOICES = ("aces", "reinhard", "clamp")
REFLECTION_CHOICES = ("raytrace", "ssr", "planar", "cubemap", "hybrid")
REFRACTION_CHOICES = ("raytrace", "screen")
CAUSTICS_CHOICES = ("none", "texture", "raytrace")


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


def add_render_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``render`` subcommand to an ``argparse`` subparsers object; returns its parser."""
    p = subparsers.add_parser(
        "render", help="ray-trace a USD scene to an image (.png, .exr, .hdr, .npy)",
        description="Ray-trace SCENE (water prims with their wave models, meshes, camera, sun, dome light) at "
                    "time T and write IMG: .png is tone-mapped sRGB, .exr, .hdr and .npy are linear float RGB. "
                    "With --frames N > 1, frame k (time T + k / FPS) goes to IMG with _kkkk inserted before "
                    "the extension (out_0000.png, out_0001.png, ...).")
    p.add_argument("scene", help="input stage (.usda/.usdc/.usd)")
    p.add_argument("--out", required=True, metavar="IMG", help="output image: .png, .exr, .hdr or .npy")
    p.add_argument("--time", type=float, default=0.0, metavar="T", help="time of the (first) frame [s] (default: 0)")
    p.add_argument("--width", type=int, default=640, metavar="W", help="image width [pixels] (default: %(default)s)")
    p.add_argument("--height", type=int, default=360, metavar="H", help="image height [pixels] (default: %(default)s)")
    p.add_argument("--frames", type=int, default=1, metavar="N", help="number of frames (default: 1)")
    p.add_argument("--fps", type=float, default=None, metavar="F",
                   help="frames per second for --frames (default: the stage's timeCodesPerSecond)")
    p.add_argument("--device", default=None, help="Warp device: cpu, cuda:0, ... (default: Warp's default)")
    p.add_argument("--fresnel", choices=FRESNEL_CHOICES, default="exact",
                   help="Fresnel reflectance: exact dielectric or Schlick's approximation (default: exact)")
    p.add_argument("--specular", choices=SPECULAR_CHOICES, default="ggx",
                   help="sun highlight on the water (default: ggx)")
    p.add_argument("--max-bounces", type=int, default=2, metavar="K",
                   help="water-surface interactions per path, 0..7 (default: %(default)s)")
    p.add_argument("--exposure", type=float, default=1.0, metavar="E",
                   help="exposure multiplier before tone mapping (.png only; default: 1)")
    p.add_argument("--tonemap", choices=TONEMAP_CHOICES, default="aces", help="tone curve for .png (default: aces)")
    p.add_argument("--supersample", type=int, default=1, metavar="K",
                   help="K x K rays per pixel, box-filtered (anti-aliasing; default: 1)")
    p.add_argument("--reflections", choices=REFLECTION_CHOICES, default="raytrace",
                   help="primary water reflection: ray traced, screen-space (SSR, sky cubemap on a miss), planar "
                        "(mirror camera at half resolution), sky cubemap, or hybrid SSR + planar (default: raytrace)")
    p.add_argument("--refraction", choices=REFRACTION_CHOICES, default="raytrace",
                   help="primary water refraction: ray traced or screen-space (default: raytrace)")
    p.add_argument("--caustics", choices=CAUSTICS_CHOICES, default="none",
                   help="caustics on the floor under the water: none, a projected procedural texture, or ray-traced "
                        "sun rays splatted into a caustics map blended over frames (default: none)")
    p.add_argument("--water", default=None, metavar="PRIM", help="render only this water prim path")
    p.add_argument("--quiet", action="store_true", help="no progress bar or notes")
    return p


def frame_path(path: str, index: int, frames: int) -> str:
    """``path`` itself for a single frame, else ``stem_{index:04d}.ext``."""
    if frames == 1:
        return path
    stem, ext = os.path.splitext(path)
    return f"{stem}_{index:04d}{ext}"


def cmd_render(args) -> int:
    """Run ``warpwater render``; bad input raises :class:`warpwater.core.WarpwaterError`.

    Everything that can be checked before rendering is (sizes, frame count, output extension
    and folder, the EXR library), so a bad command writes no file at all; each image is
    written atomically.
    """
    import warp as wp

    from ..core import WarpwaterError, check_finite, check_int, check_output_path, check_positive
    from .image import check_output_extension, save_output
    from .scene_adapter import SceneRenderer

    width = check_int("--width", args.width, 1, 1 << 15)
    height = check_int("--height", args.height, 1, 1 << 15)
    frames = check_int("--frames", args.frames, 1, 100000)
    time0 = float(check_finite("--time", args.time))
    exposure = float(check_positive("--exposure", args.exposure))
    max_bounces = check_int("--max-bounces", args.max_bounces, 0, 7)
    supersample = check_int("--supersample", getattr(args, "supersample", 1), 1, 16)
    out = os.fspath(args.out)
    check_output_extension(out, "--out")
    targets = [frame_path(out, k, frames) for k in range(frames)]
    check_output_path("--out", targets[0])
    fps = None if args.fps is None else float(check_positive("--fps", args.fps))
    if not os.path.isfile(args.scene):
        what = "is a folder, not a USD file" if os.path.isdir(args.scene) else "does not exist"
        raise WarpwaterError(f"scene {args.scene!r} {what}")

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        renderer = SceneRenderer.from_usd(args.scene, width, height, device=args.device, water_prim=args.water,
                                          fresnel=args.fresnel, specular=args.specular, max_bounces=max_bounces,
                                          supersample=supersample)
    renderer.passes = frame_passes(renderer, getattr(args, "reflections", "raytrace"),
                                   getattr(args, "refraction", "raytrace"), getattr(args, "caustics", "none"))
    if not args.quiet:
        for note in renderer.notes or [str(w.message) for w in caught]:
            print(f"warpwater render: note: {note}", file=sys.stderr)
    fps = fps if fps is not None else float(renderer.scene.fps)
    from tqdm import tqdm

    bar = tqdm(total=frames, desc=f"render {os.path.basename(out)}", unit="frame",
               disable=args.quiet or frames == 1, leave=False)
    for k, target in enumerate(targets):
        rgb, _ = renderer.render(time0 + k / fps, buffers=False)
        save_output(target, rgb, exposure=exposure, tonemap=args.tonemap)
        bar.update(1)
    bar.close()
    wp.synchronize_device(renderer.device)
    what = targets[0] if frames == 1 else f"{targets[0]} .. {targets[-1]} ({frames} frames at {fps:g} fps)"
    print(f"wrote {what} ({width}x{height})")
    return 0
