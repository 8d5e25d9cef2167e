"""The ray tracer's launch tunables live where the launches read them, so ``raytrace.X = v``
(examples/gpu_sweep.py, the tests' monkeypatching) changes the next render; and the modules
split out of raytrace.py do not import it back (no import cycle)."""

import ast
import importlib
import pkgutil
from pathlib import Path

import warpwater.render
from warpwater.render import raytrace

TUNABLES = ("WAVEFRONT_BLOCK_DIM", "WAVEFRONT_MAX_REGISTERS", "WAVEFRONT_TILE", "WAVEFRONT_QUEUE_FACTOR",
            "BUFFERS_BLOCK_DIM", "BUFFERS_MAX_REGISTERS", "BUFFERS_TILE")
SPLIT_MODULES = ("scene_args", "tracing", "shading", "wavefront", "render_passes", "scene_data")


def test_tunables_are_read_from_raytrace_at_launch():
    """Each tunable is a global of raytrace.py read by the Renderer's launch code (which runs
    with raytrace's globals), and no other render module holds a copy a launch could read."""
    launch_code = (raytrace.Renderer.render, raytrace.Renderer._wavefront_queues)
    for f in launch_code:
        assert f.__globals__ is vars(raytrace), f.__qualname__
    read, codes = set(), [f.__code__ for f in launch_code]
    while codes:  # the functions and the code nested in them (generator expressions)
        c = codes.pop()
        read |= set(c.co_names)
        codes += [k for k in c.co_consts if hasattr(k, "co_names")]
    for name in TUNABLES:
        assert name in vars(raytrace), name
        assert name in read, f"{name} is not read by Renderer.render / _wavefront_queues"
    for info in pkgutil.iter_modules(warpwater.render.__path__):
        if info.name in ("raytrace", "__main__"):
            continue
        mod = importlib.import_module(f"warpwater.render.{info.name}")
        held = [n for n in TUNABLES if n in vars(mod)]
        assert held == [], f"warpwater.render.{info.name} defines {held}: raytrace.X = v would not reach it"


def test_split_modules_do_not_import_raytrace():
    root = Path(warpwater.render.__file__).parent
    for name in SPLIT_MODULES:
        tree = ast.parse((root / f"{name}.py").read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target = ("." * node.level) + (node.module or "")
                assert target not in (".raytrace", "warpwater.render.raytrace"), f"{name}.py imports {target}"
                assert not (target == "." and any(a.name == "raytrace" for a in node.names)), name
            elif isinstance(node, ast.Import):
                assert all(a.name != "warpwater.render.raytrace" for a in node.names), name
