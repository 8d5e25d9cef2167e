"""Argument parsers of the ``render`` and ``plan`` subcommands, importable without Warp.

``warpwater --help`` builds every parser; keeping them here (argparse only) lets it answer
without importing Warp, USD or numpy. The commands themselves live in
:mod:`warpwater.render.cli` and :mod:`warpwater.plan`.
"""

from __future__ import annotations

import argparse

FRESNEL_CHOICES = ("exact", "schlick")
SPECULAR_CHOICES = ("ggx", "blinn_phong", "none")
TONEMAP_CHOICES = ("aces", "reinhard", "clamp")
REFLECTION_CHOICES = ("raytrace", "ssr", "planar", "cubemap", "hybrid")
REFRACTION_CHOICES = ("raytrace", "screen")
CAUSTICS_CHOICES = ("none", "texture", "raytrace")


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
    p.add_argument("--supersample", type=int, default=2, metavar="K",  # render.scene_adapter.DEFAULT_SUPERSAMPLE
                   help="K x K rays per pixel, box-filtered (anti-aliasing; default: %(default)s)")
    p.add_argument("--reflections", choices=REFLECTION_CHOICES, default="raytrace",
                   help="primary water reflection: ray traced, screen-space (SSR, sky cubemap on a miss), planar "
                        "(mirror camera at half resolution), sky cubemap, or hybrid SSR + planar (default: raytrace)")
    p.add_argument("--refraction", choices=REFRACTION_CHOICES, default="raytrace",
                   help="primary water refraction: ray traced or screen-space (default: raytrace)")
    p.add_argument("--caustics", choices=CAUSTICS_CHOICES, default="none",
                   help="caustics on the floor under the water: none, a projected procedural texture, or ray-traced "
                        "sun rays splatted into a caustics map blended over frames (default: none)")
    p.add_argument("--water-optics", default=None, metavar="PRESET",
                   help="water optics preset over the stage's warpwater:optics: clear (no absorption or "
                        "scattering), pure_water (the default), the Jerlov ocean types jerlov_i, jerlov_ia, "
                        "jerlov_ib, jerlov_ii, jerlov_iii (clearest to greenest), or muddy_river; values and "
                        "sources in docs/usd-schema.md")
    p.add_argument("--absorption", type=float, nargs=3, default=None, metavar=("R", "G", "B"),
                   help="water absorption coefficient sigma_a per channel [1/m], >= 0 (over the stage and the preset)")
    p.add_argument("--scattering", type=float, nargs=3, default=None, metavar=("R", "G", "B"),
                   help="water scattering coefficient sigma_s per channel [1/m], >= 0 (over the stage and the preset)")
    p.add_argument("--volume", choices=("traced", "shafts", "fog", "deep"), default=None,
                   help="light scattered in the water (with a scattering coefficient): traced single scattering "
                        "with god rays, the same with the sun's beam from a light-space map (cheaper), analytic fog (no "
                        "shafts) or the deep-water body colour (default: traced)")
    p.add_argument("--volume-steps", type=int, default=None, metavar="N",
                   help="samples per underwater segment of --volume traced/shafts, 1..1024 (default: 16)")
    p.add_argument("--volume-resolution", type=int, default=None, metavar="K",
                   help="march the first underwater segments at 1/K resolution, 1..16 (default: the image height "
                        "/ 135, within 1..8)")
    p.add_argument("--water", default=None, metavar="PRIM", help="render only this water prim path")
    p.add_argument("--workers", type=int, default=1, metavar="K",
                   help="render the frames on K Ray workers, one device each (K > 1 needs Ray: pip install "
                        "\"warpwater[distributed]\"; default: 1, this process; docs/scale-out.md)")
    p.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="join the Ray cluster at ADDR (host:port or ray://host:port) instead of starting a local "
                        "one for --workers")
    p.add_argument("--resume", action="store_true",
                   help="keep the frames already written (a manifest beside them, IMG.render.json, holds a hash "
                        "of the scene file and the options; a changed scene or option is refused)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or notes")
    return p


def add_plan_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``plan`` subcommand to an ``argparse`` subparsers object; returns its parser."""
    p = subparsers.add_parser("plan", help="the cheapest water configuration that meets a scene's needs",
                              description="Read a USD scene's water extent, camera, wind and bodies and pick the "
                                          "cheapest wave model, resolution, cascades, reflection and caustics "
                                          "methods and body samples that meet them, from measured tables.")
    p.add_argument("scene", help="input stage (.usda/.usdc/.usd)")
    p.add_argument("--budget-ms", type=float, default=None, help="frame budget for the water [ms]")
    p.add_argument("--error", type=float, default=None, help="relative height error bound (default 1e-2)")
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda", "gpu"), help="which measured table")
    p.add_argument("--table", default=None, help="a table JSON from `python -m warpwater.bench.tables`")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    return p
