"""Hull masking in the ray tracer: no water surface inside a floating body's dry volume.

A body's dry volume (``BodySpec.dry_volume``, ``bodies/dry_volume.py``: the closed interior of a
hollow hull) is kept as a world-space ``wp.Mesh`` that follows the body (its points moved and the
BVH refit per frame, like the body's own scenery mesh). :func:`~warpwater.render.tracing.trace_water`
passes every water hit inside one (ray-parity inside test against the closed mesh) and goes on
along the ray, so every water query of the renderer (view rays, reflections, refractions, shadow
and caustic rays) sees no water inside a hull: looking into a boat one sees its floor, not the
sea's surface through it. With no dry volume the tracer's water query is unchanged (one branch
on ``SceneArgs.dry_count``).
"""

from dataclasses import dataclass, replace

import numpy as np
import warp as wp

from ..core import WarpwaterError


@dataclass
class DryVolume:
    """A dry volume for :class:`~warpwater.render.scene_data.RenderScene`: a closed, world-space
    ``wp.Mesh`` (update its points and ``refit()`` as the body moves) and its reach [m], the
    diagonal of its bounding box (every inside point has a face within it)."""

    mesh: wp.Mesh
    reach: float

    def __post_init__(self):
        if not isinstance(self.mesh, wp.Mesh):
            raise WarpwaterError(f"DryVolume mesh must be a wp.Mesh, got {type(self.mesh).__name__}")
        self.reach = float(self.reach)
        if not np.isfinite(self.reach) or self.reach <= 0.0:
            raise WarpwaterError(f"DryVolume reach must be a finite length > 0 [m], got {self.reach!r}")


def dry_reach(vertices) -> float:
    """Bounding-box diagonal of ``vertices`` [m], padded 1% (+1 mm) for motion between refits."""
    v = np.asarray(vertices, np.float64)
    return float(np.linalg.norm(v.max(0) - v.min(0)) * 1.01 + 1e-3)


def dry_spec(spec):
    """A copy of a :class:`~warpwater.bodies.BodySpec` whose shape is its dry volume (so the
    scenery helpers place and track it like the body), or None when it has none."""
    if getattr(spec, "dry_volume", None) is None:
        return None
    v, f = spec.dry_volume
    return replace(spec, shape="mesh", vertices=np.asarray(v, np.float64), faces=np.asarray(f, np.int64),
                   dry_volume=None)


def device_arrays(volumes, device) -> tuple[int, wp.array, wp.array]:
    """(count, mesh ids, reaches) of ``volumes`` on ``device`` (one dummy entry when empty)."""
    for k, v in enumerate(volumes):
        if not isinstance(v, DryVolume):
            raise WarpwaterError(f"dry_volumes[{k}] must be a DryVolume, got {type(v).__name__}")
        if v.mesh.points.device != device:
            raise WarpwaterError(f"dry_volumes[{k}] lives on {v.mesh.points.device}, the renderer on {device}")
    ids = np.array([v.mesh.id for v in volumes] or [0], dtype=np.uint64)
    reach = np.array([v.reach for v in volumes] or [0.0], dtype=np.float32)
    return len(volumes), wp.array(ids, dtype=wp.uint64, device=device), wp.array(reach, dtype=float, device=device)


__all__ = ["DryVolume", "device_arrays", "dry_reach", "dry_spec"]
