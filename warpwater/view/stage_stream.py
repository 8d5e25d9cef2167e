"""A simulated stage read one frame at a time, for playback in the viewer.

Nothing is loaded up front but the stage itself and the (small) body pose tracks: the water's
points, normals and ``primvars:foam`` at time t are read when frame t is shown, at time code
c = t * timeCodesPerSecond, where USD interpolates linearly between the written samples
(p = (1 - w) p_a + w p_b, w = (c - c_a) / (c_b - c_a), held at the first / last sample outside
them: the same rule as :mod:`warpwater.render.water_playback`). So the frames held in memory are
one (the one being sent), whatever the number of samples. A ``.usdc`` stage reads its arrays
from the file on demand; a ``.usda`` stage is parsed whole by USD when it is opened (its text
holds every sample).

Floating bodies follow their written ``xformOp:translate`` / ``xformOp:orient`` samples
(linear / normalised-linear between samples); scenery meshes with time-sampled points (a boat's
hull in a dynamic-wave stage) follow them with the same linear rule (the ``lerp_samples`` kernel
of water_playback; ``read_scene`` has already read those samples, which are small), the others
are drawn at rest.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..core import WarpwaterError
from ..render.water_playback import bracket


@dataclass
class WaterView:
    """What the viewer draws of one water mesh besides its per-frame data."""

    path: str
    faces: np.ndarray
    """(F, 3) uint32 triangles."""
    count: int
    local_to_world: np.ndarray | None
    has_normals: bool = True
    has_foam: bool = False


@dataclass
class BodyView:
    """A floating body: its mesh in its shape frame and its colour (linear RGB)."""

    name: str
    points: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float]


@dataclass
class SceneryView:
    """A scenery mesh baked to world space."""

    name: str
    points: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float]


@dataclass
class Frame:
    """One frame: per water mesh (points, normals or None, foam or None) in its local frame, and
    each body's pose (B, 7): position (3) and orientation quaternion (x, y, z, w)."""

    time: float
    water: list
    body_poses: np.ndarray
    scenery: list = field(default_factory=list)
    """(index into the source's ``scenery``, (V, 3) world points) of each moving scenery mesh."""


def scenery_views(meshes) -> list[SceneryView]:
    """World-space :class:`SceneryView` of each :class:`warpwater.io.MeshData` (world = [p, 1] M)."""
    out = []
    for m in meshes:
        mat = np.asarray(m.local_to_world, np.float64)
        pts = np.asarray(m.points, np.float64) @ mat[:3, :3] + mat[3, :3]
        out.append(SceneryView(m.path, pts.astype(np.float32), np.asarray(m.face_indices, np.uint32),
                               tuple(m.color)))
    return out


def body_views(bodies) -> list[BodyView]:
    """:class:`BodyView` of each :class:`warpwater.bodies.BodySpec` (its drawing mesh)."""
    out = []
    for i, b in enumerate(bodies):
        pts, faces = b.triangle_mesh()
        out.append(BodyView(b.name or b.prim_path or f"body{i}", np.asarray(pts, np.float32),
                            np.asarray(faces, np.uint32), tuple(b.color)))
    return out


class MovingScenery:
    """A scenery mesh's time-sampled points on the device: :meth:`at` gives its world points at a
    time code."""

    def __init__(self, mesh, device="cpu"):
        import warp as wp

        from .water_mesh import WaterShader

        samples = np.asarray(mesh.point_samples, np.float32)
        self.times = np.asarray(mesh.point_time_codes, np.float64)
        self.count = samples.shape[1]
        self.samples = wp.array(samples.reshape(-1, 3), dtype=wp.vec3, device=device)
        self.local = wp.empty(self.count, dtype=wp.vec3, device=device)
        self.shader = WaterShader(self.count, mesh.local_to_world, device=device)
        self.device = device

    def at(self, code: float) -> np.ndarray:
        from ..render import bands
        from ..render.water_playback import lerp_samples

        a, b, w = bracket(self.times, code)
        bands.launch(lerp_samples, self.count, [self.samples, a * self.count, b * self.count, w], [self.local],
                     self.device)
        return self.shader.shade(self.local)[0].copy()


def moving_scenery(meshes) -> list:
    """(index, :class:`MovingScenery`) of the meshes with two or more time samples of points."""
    return [(i, MovingScenery(m)) for i, m in enumerate(meshes)
            if getattr(m, "point_time_codes", None) is not None and getattr(m, "point_samples", None) is not None
            and len(m.point_time_codes) >= 2]


def track_pose(times: np.ndarray, pos: np.ndarray, ori: np.ndarray, code: float) -> np.ndarray:
    """(7,) pose at time code ``code`` of one body's samples: position lerped, orientation
    nlerped on the shorter arc (held outside the samples)."""
    a, b, w = bracket(times, code)
    qa, qb = ori[a], ori[b]
    if float(qa @ qb) < 0.0:
        qb = -qb
    q = (1.0 - w) * qa + w * qb
    return np.concatenate([(1.0 - w) * pos[a] + w * pos[b], q / np.linalg.norm(q)])


class StageStream:
    """A simulated stage's water, bodies, scenery and camera, with :meth:`frame` reading one frame.

    Args:
        path: a stage written by ``warpwater simulate`` (any stage whose water prim is a mesh
            with time-sampled points).
        water_prim: only this water prim (default: every one).
    """

    def __init__(self, path: str | os.PathLike, water_prim: str | None = None):
        from pxr import UsdGeom

        from ..io.usd_read import triangulate
        from ..io.usd_stage import open_stage, stage_units
        from ..scene import load_scene

        path = os.fspath(path)
        self.scene = scene = load_scene(path, water_prim=water_prim)
        for body in scene.water:
            body.frames = None  # a dynamic layer's written frames (read by load_scene for renderers): not kept
        self.stage = stage = open_stage(path)
        self.units = units = stage_units(stage, path)
        self.tcps = float(units.time_codes_per_second)
        self.water, self._attrs, codes = [], [], []
        for body in scene.water:
            prim = stage.GetPrimAtPath(body.prim_path)
            if not prim or not prim.IsA(UsdGeom.Mesh):
                continue
            mesh = UsdGeom.Mesh(prim)
            points = mesh.GetPointsAttr()
            samples = points.GetTimeSamples()
            if not samples:
                continue
            faces = triangulate(np.asarray(mesh.GetFaceVertexCountsAttr().Get()),
                                np.asarray(mesh.GetFaceVertexIndicesAttr().Get()), f"water mesh {body.prim_path}",
                                left_handed=mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded)
            normals = mesh.GetNormalsAttr()
            normals = normals if normals.GetNumTimeSamples() else None
            foam = UsdGeom.PrimvarsAPI(prim).GetPrimvar("foam")
            foam = foam if foam and foam.GetAttr().GetNumTimeSamples() else None
            count = len(points.Get(samples[0]))
            self.water.append(WaterView(body.prim_path, faces.astype(np.uint32), count, body.local_to_world,
                                        has_normals=normals is not None, has_foam=foam is not None))
            self._attrs.append((points, normals, foam))
            codes.extend((samples[0], samples[-1]))
        if not self.water:
            raise WarpwaterError(f"{path!r} has no time-sampled water mesh (not a simulated stage): write one with "
                                 "`warpwater simulate SCENE --out STAGE`, or watch the scene simulate with "
                                 "`warpwater view SCENE --live`")
        self.start = min(codes) / self.tcps
        self.end = max(codes) / self.tcps
        self.frame_step = 1.0 / self.tcps
        self.bodies = body_views(scene.bodies)
        self._tracks = [scene.body_tracks.get(b.prim_path) for b in scene.bodies]
        self._rest = np.array([[*b.position, *b.orientation] for b in scene.bodies], np.float64).reshape(-1, 7)
        self.scenery = scenery_views(scene.meshes)
        self.moving = moving_scenery(scene.meshes)
        self.camera, self.sun = scene.camera, scene.sun
        self.path = path

    def body_poses(self, t: float) -> np.ndarray:
        """(B, 7) poses at time t [s] (bodies without written samples at their initial pose)."""
        code = float(t) * self.tcps
        poses = self._rest.copy()
        for i, track in enumerate(self._tracks):
            if track is not None:
                poses[i] = track_pose(np.asarray(track[0]), np.asarray(track[1]), np.asarray(track[2]), code)
        return poses

    def frame(self, t: float) -> Frame:
        """The water and body poses at time t [s] (read from the stage now, nothing cached)."""
        from pxr import Usd

        t = min(max(float(t), self.start), self.end)
        code = Usd.TimeCode(t * self.tcps)
        water = []
        for view, (points, normals, foam) in zip(self.water, self._attrs):
            p = self.units.points(np.asarray(points.Get(code), dtype=np.float32))
            n = None if normals is None else self.units.vectors(np.asarray(normals.Get(code), dtype=np.float32))
            f = None if foam is None else np.asarray(foam.ComputeFlattened(code), dtype=np.float32)
            if p.shape[0] != view.count:
                raise WarpwaterError(f"water mesh {view.path}: {p.shape[0]} points at time {t:g} s, {view.count} "
                                     "at the first sample; varying topology is not supported")
            water.append((p, n, f))
        scenery = [(i, m.at(t * self.tcps)) for i, m in self.moving]
        return Frame(t, water, self.body_poses(t), scenery)
