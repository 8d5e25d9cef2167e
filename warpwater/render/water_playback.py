"""Playing back a simulated stage's written water frames (issue 17, point 5).

A dynamic wave layer's water depends on what drove it (moving sources, impulses, coupled bodies:
``warpwater.scene_dynamic``), which the model attributes alone do not reproduce. When a loaded
stage holds time-sampled points for such a water prim (``WaterBody.frames``, read by
``scene_dynamic.attach_frames``), the renderer plays them back instead of re-evaluating the model:
at time t, time code c = t * timeCodesPerSecond, between the written codes c_a <= c < c_b,

    p = (1 - w) p_a + w p_b,    w = (c - c_a) / (c_b - c_a)

(held at the first / last frame outside them), likewise the normals (normalised when placed) and
the foam primvar: USD's linear interpolation of time samples. Per-vertex work in Warp kernels.
"""

from typing import Any

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS
from . import bands

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def lerp_samples(samples: wp.array(dtype=Any), offset_a: int, offset_b: int, w: float, out: wp.array(dtype=Any),
                 band_start: int):
    """out[i] = (1 - w) a_i + w b_i, a and b one frame's samples each (points, normals: vec3; foam:
    float)."""
    i = wp.tid() + band_start
    out[i] = (1.0 - w) * samples[offset_a + i] + w * samples[offset_b + i]


def bracket(times: np.ndarray, code: float) -> tuple[int, int, float]:
    """(a, b, w) of the written codes around ``code`` (held outside them)."""
    if code <= times[0]:
        return 0, 0, 0.0
    if code >= times[-1]:
        n = len(times) - 1
        return n, n, 0.0
    b = int(np.searchsorted(times, code, side="right"))
    a = b - 1
    return a, b, float((code - times[a]) / (times[b] - times[a]))


class WaterPlayback:
    """The written frames of one water surface on the device; :meth:`apply` writes them at t into
    the surface's points, normals and foam (the arrays it places into the renderer's mesh)."""

    def __init__(self, frames, device):
        self.times = np.asarray(frames.time_codes, dtype=np.float64)
        self.tcps = float(frames.time_codes_per_second)
        t, v = frames.points.shape[:2]
        self.count = v
        self.points = wp.array(frames.points.reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device=device)
        self.normals = None if frames.normals is None else wp.array(
            frames.normals.reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device=device)
        foam = frames.primvars.get("foam")
        self.foam = None if foam is None else wp.array(foam.reshape(-1).astype(np.float32), dtype=float, device=device)
        self.current_foam = None if foam is None else wp.zeros(v, dtype=float, device=device)
        """The foam at the last ``apply`` where the surface has no foam array of its own (a foam field's
        frames over a model without foam, issue 21)."""
        self.device = device

    foam_only = False
    """Play back only the foam (a foam field's frames over waves the surface evaluates exactly itself:
    no dynamic layer; set by the renderer)."""

    def apply(self, t: float, surf) -> None:
        a, b, w = bracket(self.times, float(t) * self.tcps)
        oa, ob, n = a * self.count, b * self.count, self.count
        if not self.foam_only:
            bands.launch(lerp_samples, n, [self.points, oa, ob, w], [surf.points], self.device)
        if self.normals is not None and surf.normals is not None and not self.foam_only:
            bands.launch(lerp_samples, n, [self.normals, oa, ob, w], [surf.normals], self.device)
        if self.foam is not None:
            out = surf.foam if surf.foam is not None else self.current_foam
            bands.launch(lerp_samples, n, [self.foam, oa, ob, w], [out], self.device)
