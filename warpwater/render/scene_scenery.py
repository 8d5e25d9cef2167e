"""Scenery of a rendered scene on the device: static meshes, time-sampled meshes (USD point
samples, played back linearly between time codes), floating bodies at rest or following their
simulated poses; and the USD (row-vector) to Warp (column-vector) matrix conversions."""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, RAY_BVH, WarpwaterError, check_finite
from . import bands
from .scene_data import Material, SceneMesh
from .texture import Texture, load_image

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def lerp_points(samples: wp.array(dtype=wp.vec3), offset_a: int, offset_b: int, w: float, m: wp.mat44,
                points: wp.array(dtype=wp.vec3), band_start: int):
    """points[i] = M ((1 - w) a_i + w b_i): time-sampled scenery between two samples."""
    i = wp.tid() + band_start
    p = (1.0 - w) * samples[offset_a + i] + w * samples[offset_b + i]
    points[i] = wp.transform_point(m, p)


def _warp_mat(row_major_gf: np.ndarray) -> wp.mat44:
    """A USD/Gf row-vector matrix (p M) as Warp's column-vector mat44 (M^T p)."""
    return wp.mat44(*np.asarray(row_major_gf, np.float64).T.astype(np.float32).ravel())


def _normal_mat(row_major_gf: np.ndarray) -> wp.mat44:
    a = np.asarray(row_major_gf, np.float64).T[:3, :3]
    n = np.eye(4)
    n[:3, :3] = np.linalg.inv(a).T
    return wp.mat44(*n.astype(np.float32).ravel())


def body_mesh_at_rest(spec):
    """(world points, faces, colour) of a :class:`warpwater.bodies.BodySpec` at its initial pose
    (frame 0 of a simulation; later poses live in the simulated stage's transforms)."""
    pts, faces = spec.triangle_mesh()
    rot = _quat_matrices(np.asarray([spec.orientation], np.float64))[0]
    world = pts @ rot.T + np.asarray(spec.position, np.float64)
    return world, faces, tuple(spec.color)


def _quat_matrices(q: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices of unit quaternions (T, 4) x, y, z, w (column-vector convention)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


def body_mesh_track(spec, times, positions, orientations):
    """A time-sampled scenery mesh (the ``MeshData`` fields the renderer reads) of a body that
    follows its simulated poses: world points per time code, interpolated between samples at
    render time like any time-sampled USD mesh."""
    from ..io.usd_read import MeshData

    pts, faces = spec.triangle_mesh()
    rot = _quat_matrices(np.asarray(orientations, np.float64))
    samples = np.einsum("tij,vj->tvi", rot, pts) + np.asarray(positions, np.float64)[:, None, :]
    return MeshData(path=spec.prim_path or "", points=samples[0], face_indices=faces, normals=None, uv=None,
                    local_to_world=np.eye(4), color=tuple(spec.color),
                    point_time_codes=np.asarray(times, np.float64), point_samples=samples)


class Scenery:
    """One scenery mesh on the device (static, or following time-sampled points)."""

    def __init__(self, item, index: int, device, fps: float):
        self.samples = None
        if isinstance(item, SceneMesh):
            self.scene_mesh = item
            return
        if isinstance(item, tuple) and len(item) in (2, 3) and not isinstance(item[0], wp.Mesh):
            from ..io.meshes import check_mesh

            pts, faces = check_mesh(item[0], item[1], f"scene.meshes[{index}]")
            color = item[2] if len(item) == 3 else (0.5, 0.5, 0.5)
            self.scene_mesh = SceneMesh(self._mesh(pts, faces, device), Material(diffuse=color), f"mesh{index}")
            return
        if isinstance(item, tuple) and len(item) == 2:
            self.scene_mesh = SceneMesh(item[0], item[1])
            return
        if not all(hasattr(item, k) for k in ("points", "face_indices", "local_to_world", "color")):
            raise WarpwaterError(f"scene.meshes[{index}] must be a warpwater.io.MeshData, a SceneMesh or a "
                                 f"(points, faces[, color]) tuple, got {type(item).__name__}")
        from ..io.meshes import check_mesh

        where = f"scene mesh {getattr(item, 'path', index)}"
        m = np.asarray(item.local_to_world, np.float64)
        pts, faces = check_mesh(item.points, item.face_indices, where)
        world = pts.astype(np.float64) @ m[:3, :3] + m[3, :3]
        material = self._material(item, faces.shape[0], where)
        mesh = self._mesh(world, faces, device)
        self.scene_mesh = SceneMesh(mesh, material, str(getattr(item, "path", "")))
        times = getattr(item, "point_time_codes", None)
        samples = getattr(item, "point_samples", None)
        if times is not None and samples is not None and len(times) >= 2:
            samples = check_finite(f"{where} point samples", samples)
            if samples.shape[1:] != pts.shape:
                raise WarpwaterError(f"{where}: point samples have shape {samples.shape[1:]}, the mesh {pts.shape}")
            self.times = np.asarray(times, np.float64)
            self.count = pts.shape[0]
            self.samples = wp.array(samples.reshape(-1, 3).astype(np.float32), dtype=wp.vec3, device=device)
            self.matrix = _warp_mat(m)
            self.fps = fps
            self.device = device

    @staticmethod
    def _mesh(points, faces, device) -> wp.Mesh:
        return wp.Mesh(points=wp.array(np.asarray(points, np.float32), dtype=wp.vec3, device=device),
                       indices=wp.array(np.asarray(faces, np.int32).ravel(), dtype=wp.int32, device=device),
                       bvh_constructor=RAY_BVH)

    @staticmethod
    def _texture(spec, where):
        if spec is None:
            return None
        try:
            img = load_image(spec.file, spec.color_space if spec.color_space in ("auto", "sRGB", "raw") else "auto",
                             name=f"texture file (UsdUVTexture {spec.shader} inputs:file = @{spec.authored}@)")
        except WarpwaterError as exc:
            raise WarpwaterError(f"{where}: {exc}") from None
        channel = spec.channel
        if channel in ("r", "g", "b"):
            img = np.repeat(img[:, :, "rgb".index(channel)][:, :, None], 3, axis=2)
        elif channel == "a":
            img = np.ones_like(img)  # alpha is not loaded: opaque
        wrap = {"useMetadata": "repeat"}
        return Texture(img, wrap.get(spec.wrap_s, spec.wrap_s), wrap.get(spec.wrap_t, spec.wrap_t),
                       spec.scale, spec.bias, spec.file)

    def _material(self, item, n_faces: int, where: str) -> Material:
        color = tuple(float(c) for c in item.color)
        emissive = tuple(float(c) for c in getattr(item, "emissive_color", (0.0, 0.0, 0.0)))
        dtex = self._texture(getattr(item, "diffuse_texture", None), where)
        etex = self._texture(getattr(item, "emissive_texture", None), where)
        face_uv = getattr(item, "face_uv", None)
        if (dtex is not None or etex is not None) and face_uv is None:
            spec = getattr(item, "diffuse_texture", None) or getattr(item, "emissive_texture", None)
            raise WarpwaterError(f"{where} has a texture ({spec.shader}) but no texture coordinates "
                                 f"(primvars:{spec.varname})")
        if face_uv is not None and face_uv.shape[0] != n_faces:
            raise WarpwaterError(f"{where}: face_uv has {face_uv.shape[0]} triangles, the mesh {n_faces}")
        return Material(diffuse=color, emissive=emissive, diffuse_texture=dtex, emissive_texture=etex,
                        face_uv=face_uv if (dtex is not None or etex is not None) else None)

    def update(self, t: float):
        if self.samples is None:
            return
        tc = float(t) * self.fps
        times = self.times
        if tc <= times[0]:
            ia = ib = 0
            w = 0.0
        elif tc >= times[-1]:
            ia = ib = len(times) - 1
            w = 0.0
        else:
            ib = int(np.searchsorted(times, tc, side="right"))
            ia = ib - 1
            w = (tc - times[ia]) / (times[ib] - times[ia])
        mesh = self.scene_mesh.mesh
        bands.launch(lerp_points, self.count, [self.samples, ia * self.count, ib * self.count, float(w), self.matrix],
                     [mesh.points], self.device)
        mesh.refit()
