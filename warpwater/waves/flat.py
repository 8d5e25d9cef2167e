"""Calm water: a flat surface at a constant level, optionally with a uniform current."""


import warp as wp

from ..core import WarpwaterError, check_finite
from .base import WaveModel, WaveSample, register_model, reject_unknown, wave_sample_zero


@wp.struct
class FlatParams:
    level: float
    current: wp.vec2


@wp.func
def flat_sample(p: FlatParams, xz: wp.vec2, t: float) -> WaveSample:
    """d = (0, level, 0); velocity = (current_x, 0, current_z)."""
    s = wave_sample_zero()
    s.displacement = wp.vec3(0.0, p.level, 0.0)
    s.velocity = wp.vec3(p.current[0], 0.0, p.current[1])
    return s


@register_model("flat")
class FlatWater(WaveModel):
    """Still water at height ``level`` [m]; ``current`` (u_x, u_z) [m/s] is felt by drag only."""

    Params = FlatParams
    sample = flat_sample

    def __init__(self, level: float = 0.0, current=(0.0, 0.0)):
        super().__init__()
        self.level = float(check_finite("level", level))
        cur = check_finite("current", current)
        if cur.shape != (2,):
            raise WarpwaterError(f"current must be (u_x, u_z) [m/s], got shape {cur.shape}")
        self.current = (float(cur[0]), float(cur[1]))

    def _make_params(self, device):
        p = FlatParams()
        p.level = self.level
        p.current = wp.vec2(*self.current)
        return p

    def to_attributes(self):
        return {"level": self.level, "current": self.current}

    @classmethod
    def from_attributes(cls, attrs):
        attrs = dict(attrs)
        model = cls(level=attrs.pop("level", 0.0), current=attrs.pop("current", (0.0, 0.0)))
        reject_unknown("flat", attrs, ("level", "current"))
        return model
