"""warpwater: real-time-style water in NVIDIA Warp.

Data flow: ``waves`` (wave models as @wp.func) -> ``surface`` (displaced mesh) ->
``render`` | ``bodies`` -> ``io`` (USD). Importing this package needs only warp and numpy;
usd-core and trimesh are imported inside the I/O functions that use them.

The public names below load on first use (PEP 562 module ``__getattr__``): ``import warpwater``
itself imports nothing, so the command line parses its arguments without loading Warp. The first
public name used loads all of them together, as an eager import would. ``warpwater.flow``
registers the "flow" wave model; it is imported right after ``warpwater.waves`` however the
package is entered (``from warpwater.io import build_water_model`` included).
"""

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys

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
    ".plan": ("Plan", "SceneNeeds", "plan", "plan_scene"),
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


class _ThenImport(importlib.abc.Loader):
    """A package's own loader, then one more import once the package has run."""

    def __init__(self, loader, then: str):
        self.loader, self.then = loader, then

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module):
        self.loader.exec_module(module)
        importlib.import_module(self.then)


class _RegisterFlow(importlib.abc.MetaPathFinder):
    """Imports ``warpwater.flow`` (the "flow" wave model registers itself) after ``warpwater.waves``,
    so the model registry is complete wherever the first import comes from."""

    def find_spec(self, fullname, path, target=None):
        if fullname != f"{__name__}.waves":
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _ThenImport(spec.loader, f"{__name__}.flow")
        return spec


if not any(isinstance(f, _RegisterFlow) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterFlow())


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
