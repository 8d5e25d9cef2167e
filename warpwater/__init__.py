"""warpwater: real-time-style water in NVIDIA Warp.

Data flow: ``waves`` (wave models as @wp.func) -> ``surface`` (displaced mesh) ->
``render`` | ``bodies`` -> ``io`` (USD). Importing this package needs only warp and numpy.
"""

__version__ = "0.1.0"

from .core import GRAVITY as GRAVITY, WarpwaterError as WarpwaterError
from .waves import (
    FlatWater as FlatWater,
    LayeredWaves as LayeredWaves,
    WaveModel as WaveModel,
    model_class as model_class,
)
