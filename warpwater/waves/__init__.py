"""Wave models: each a parameter struct plus a shared ``sample`` @wp.func (see base.py)."""

from .base import (
    MODEL_REGISTRY as MODEL_REGISTRY,
    WAVE_OUTPUTS as WAVE_OUTPUTS,
    LayeredWaves as LayeredWaves,
    WaveEvaluation as WaveEvaluation,
    WaveModel as WaveModel,
    WaveSample as WaveSample,
    model_class as model_class,
    register_model as register_model,
    wave_jacobian as wave_jacobian,
    wave_normal as wave_normal,
)
from .flat import FlatWater as FlatWater
from .gerstner import GerstnerWaves as GerstnerWaves, gerstner_normal_gpugems as gerstner_normal_gpugems
from .sines import SineWaves as SineWaves
from .waveset import (
    WaveSet as WaveSet,
    deep_water_speed as deep_water_speed,
    fbm_waves as fbm_waves,
    pierson_moskowitz as pierson_moskowitz,
    wind_waves as wind_waves,
)
from .ocean import SpectralOcean as SpectralOcean
from .spectrum import Spectrum as Spectrum, Swell as Swell
from .fft import FFT2D as FFT2D
from .dynamic import DynamicWaves as DynamicWaves
