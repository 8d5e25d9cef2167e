"""Spray in the ray tracer (issue 21): a simulated stage's ``<water>_Spray`` Points as small
octahedra in the scene BVH, played back like any time-sampled scenery mesh.

Each particle of radius r at p becomes the octahedron p +- r e_k (6 points, 8 triangles; its
volume is 4/3 r^3 against the sphere's 4.19 r^3, its silhouette area 1.41-2 r^2 against pi r^2 —
droplets a few pixels wide or less, where the shape does not show). Particles keep their ring slot
(id mod ``spray_budget``, stable while a particle lives), so between two written frames the same
particle moves linearly. Slots never used are left out; a slot empty in a frame collapses to one
point (zero-area triangles, never hit) at the centroid of that frame's particles, keeping the BVH
compact. Shaded as opaque diffuse scenery of the foam's albedo: the aggregate look of spray; a
single droplet's refraction is not modelled. Meshes in the BVH rather than a splat pass: they
need no new pass (shadows, reflections and refraction see them like any scenery); see docs/foam.md
for the measured cost.
"""

import dataclasses

import numpy as np

from ..core import WarpwaterError

SPRAY_COLOR = (0.8, 0.82, 0.84)
"""Diffuse albedo of the droplets (the renderer's default foam albedo)."""

MAX_SPRAY_BYTES = 1 << 30
"""Largest point-sample array [bytes] built for one spray prim (frames x slots x 6 x 12 B)."""

_DIRS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float64)
_FACES = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]], np.int32)


def spray_track(stage, path: str, budget: int):
    """The ``MeshData`` of the spray Points prim at ``path`` (time-sampled octahedra), or None when it
    has fewer than two time samples or no particle."""
    from pxr import UsdGeom

    from ..io.usd_read import MeshData

    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.Points):
        return None
    pts = UsdGeom.Points(prim)
    times = np.asarray(pts.GetPointsAttr().GetTimeSamples(), np.float64)
    if times.size < 2:
        return None
    frames = []
    for t in times:
        p = np.asarray(pts.GetPointsAttr().Get(t) or [], np.float64).reshape(-1, 3)
        w = np.asarray(pts.GetWidthsAttr().Get(t) or [], np.float64).reshape(-1)
        i = np.asarray(pts.GetIdsAttr().Get(t) or [], np.int64).reshape(-1)
        if not (p.shape[0] == w.shape[0] == i.shape[0]):
            raise WarpwaterError(f"spray prim {path} at time code {t:g}: points, widths and ids differ in length "
                                 f"({p.shape[0]}, {w.shape[0]}, {i.shape[0]})")
        frames.append((p, w, i % budget))
    used = np.unique(np.concatenate([f[2] for f in frames]))
    k = used.size
    if k == 0:
        return None
    nbytes = times.size * k * 6 * 12
    if nbytes > MAX_SPRAY_BYTES:
        raise WarpwaterError(f"spray prim {path}: {times.size} frames of {k} particle slots need {nbytes / 1e6:.0f} MB "
                             f"of point samples (at most {MAX_SPRAY_BYTES / 1e6:.0f} MB); render fewer frames or a "
                             f"smaller warpwater:spray_budget")
    samples = np.empty((times.size, k, 6, 3), np.float32)
    for n, (p, w, slot) in enumerate(frames):
        centre = p.mean(0) if p.shape[0] else np.zeros(3)
        frame = np.broadcast_to(centre, (k, 6, 3)).copy()
        idx = np.searchsorted(used, slot)
        frame[idx] = p[:, None, :] + (0.5 * w)[:, None, None] * _DIRS[None]
        samples[n] = frame
    samples = samples.reshape(times.size, 6 * k, 3)
    fullest = int(np.argmax([f[0].shape[0] for f in frames]))  # the mesh's first points: some non-zero area
    faces = (_FACES[None] + 6 * np.arange(k, dtype=np.int32)[:, None, None]).reshape(-1, 3)
    return MeshData(path=path, points=samples[fullest], face_indices=faces, normals=None, uv=None, local_to_world=np.eye(4),
                    color=SPRAY_COLOR, point_time_codes=times, point_samples=samples)


def with_spray(scene, path):
    """``scene`` with its water's written spray (``<water>_Spray``, a simulated stage) as scenery."""
    from pxr import Usd

    from ..io.usd_spray import SPRAY_SUFFIX

    bodies = [b for b in scene.water if getattr(b, "foam_sim", None) is not None and b.foam_sim.spray is not None]
    if not bodies:
        return scene
    stage = Usd.Stage.Open(str(path))
    extra = []
    for b in bodies:
        track = spray_track(stage, b.prim_path + SPRAY_SUFFIX, int(b.foam_sim.spray.get("budget", 100_000)))
        if track is not None:
            extra.append(track)
    return dataclasses.replace(scene, meshes=list(scene.meshes) + extra) if extra else scene
