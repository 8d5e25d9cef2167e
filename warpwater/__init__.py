"""warpwater: real-time-style water in NVIDIA Warp.

Data flow: ``waves`` (wave models as @wp.func) -> ``surface`` (displaced mesh) ->
``render`` | ``bodies`` -> ``io`` (USD). Importing this package needs only warp and numpy;
usd-core and trimesh are imported inside the I/O functions that use them.

The public names below load on first use (PEP 562 module ``__getattr__``): ``import warpwater``
itself imports nothing, so the command line parses its arguments without loading Warp. The first
public name used loads all of them together, as an eager import would. The wave-model registry
imports the modules that register built-in models on its first look-up
(``warpwater.waves.base.registered_models``), however the package is entered.
"""

import importlib
import importlib.util

__version__ = "0.1.0"

_SUBMODULES = ("flow", "bodies", "scene")
_NAMES = {
    ".core": ("GRAVITY", "WATER_DENSITY", "WarpwaterError"),
    ".waves": ("FlatWater", "GerstnerWaves", "LayeredWaves", "SineWaves", "SpectralOcean", "Spectrum", "WaveModel",
               "WaveSet", "fbm_waves", "model_class", "wind_waves"),
    ".flow": ("FlowMap", "FlowWater", "generate_flow"),
    ".surface": ("WaterSurface",),
    ".bodies": ("BodyBuilder", "BodySolver", "BodySolverSettings", "BodySpec"),
    ".scene": ("Scene", "WaterBody", "default_scene", "load_scene", "simulate"),
    ".plan": ("Plan", "SceneNeeds", "plan"),
    ".plan_from_scene": ("plan_scene",),
}

__all__ = [
    "GRAVITY", "WATER_DENSITY", "WarpwaterError",
    "FlatWater", "GerstnerWaves", "LayeredWaves", "SineWaves", "SpectralOcean", "Spectrum", "WaveModel", "WaveSet", "fbm_waves",
    "model_class", "wind_waves",
    "flow", "FlowMap", "FlowWater", "generate_flow",
    "WaterSurface",
    "bodies", "BodyBuilder", "BodySolver", "BodySolverSettings", "BodySpec",
    "Scene", "WaterBody", "default_scene", "load_scene", "simulate", "scene",
    "Plan", "SceneNeeds", "plan", "plan_scene",
]


def load_all() -> None:
    """Import every public name now (what the first use of one does)."""
    g = globals()
    for module, names in _NAMES.items():
        mod = importlib.import_module(module, __name__)
        for n in names:
            g[n] = getattr(mod, n)
    for sub in _SUBMODULES:
        g[sub] = importlib.import_module("." + sub, __name__)


def __getattr__(name: str):
    if name in __all__:
        load_all()
        return globals()[name]
    if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        load_all()  # a subpackage used as an attribute (``ww.io.StageWriter``), as after an eager import
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'warpwater' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
