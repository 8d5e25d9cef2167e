"""warpwater: real-time-style water in NVIDIA Warp.

Data flow: ``waves`` (wave models as @wp.func) -> ``surface`` (displaced mesh) ->
``render`` | ``bodies`` -> ``io`` (USD). Importing this package needs only warp and numpy;
usd-core and trimesh are imported inside the I/O functions that use them.
"""

__version__ = "0.1.0"

# -- core -------------------------------------------------------------------------------------
from .core import GRAVITY as GRAVITY, WATER_DENSITY as WATER_DENSITY, WarpwaterError as WarpwaterError

# -- waves ------------------------------------------------------------------------------------
from .waves import (
    FlatWater as FlatWater,
    GerstnerWaves as GerstnerWaves,
    LayeredWaves as LayeredWaves,
    SineWaves as SineWaves,
    SpectralOcean as SpectralOcean,
    Spectrum as Spectrum,
    WaveModel as WaveModel,
    WaveSet as WaveSet,
    fbm_waves as fbm_waves,
    model_class as model_class,
    wind_waves as wind_waves,
)

# -- rivers (importing registers the "flow" wave model) ----------------------------------------
from . import flow as flow
from .flow import FlowMap as FlowMap, FlowWater as FlowWater, generate_flow as generate_flow

# -- surface ----------------------------------------------------------------------------------
from .surface import WaterSurface as WaterSurface

# -- bodies -----------------------------------------------------------------------------------
from . import bodies as bodies
from .bodies import (
    BodyBuilder as BodyBuilder,
    BodySolver as BodySolver,
    BodySolverSettings as BodySolverSettings,
    BodySpec as BodySpec,
)

# -- scenes and simulation --------------------------------------------------------------------
from . import scene as scene
from .scene import Scene as Scene, WaterBody as WaterBody, default_scene as default_scene
from .scene import load_scene as load_scene, simulate as simulate

# -- planning ---------------------------------------------------------------------------------
from .plan import Plan as Plan, SceneNeeds as SceneNeeds, plan as plan, plan_scene as plan_scene  # noqa: E402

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
