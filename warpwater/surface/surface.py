"""WaterSurface: the rest mesh displaced by a wave model on the device, with a lazily built wp.Mesh.

Each vertex with rest point r (in the prim's local frame, ``local_to_world`` M) becomes
p = M^-1 (M r + d(x0, t)), x0 = ((M r)_x, (M r)_z): the wave model is evaluated at world (x, z).
Normals transform with M^T (the inverse transpose of M^-1).
"""

import functools

import numpy as np
import warp as wp

from ..core import (KERNEL_OPTIONS, RAY_BVH, WarpwaterError, check_finite, check_int, check_memory, check_names,
                    check_positive, resolve_device)
from ..cpu_threads import launch
from ..waves.base import WaveModel, wave_normal
from .grid import build_grid_indices, build_grid_points
from .normals import vertex_normals

wp.set_module_options(KERNEL_OPTIONS)


SURFACE_OUTPUTS = ("points", "normals", "velocities", "foam", "bvh")
"""What a :class:`WaterSurface` can compute each update: per-vertex arrays ("points" always) and
"bvh", the ``wp.Mesh`` built at construction and refitted every update (without it the BVH is
built on the first access to ``mesh``)."""

WAVE_OUTPUT_OF = {"points": "displacement", "normals": "normal", "velocities": "velocity", "foam": "foam",
                  "bvh": "displacement"}
"""The wave-model output (``warpwater.waves.base.WAVE_OUTPUTS``) each surface output reads."""


def check_surface_outputs(name: str, outputs) -> frozenset:
    """``outputs`` (names of SURFACE_OUTPUTS) as a frozenset, or one clear error naming ``name``."""
    return check_names(name, outputs, SURFACE_OUTPUTS, "surface output")


@functools.cache
def displace_surface_kernel(params_type, sample_func, with_normals: bool = True, with_velocities: bool = True,
                            grid_type=None, grid_sample=None):
    """Kernel: rest vertices -> displaced points p = M^-1 (M r + d), and when compiled with them
    unit normals (M^T N, normalised) and velocities (M^-1 v) (local frame). The variants without
    normals or velocities leave those arrays (None at launch) untouched; the points are computed
    by the same expression in every variant. With ``grid_sample`` (the model's ``sample_grid``)
    the kernel takes the model's ``GridParams`` after ``params`` and samples vertex v with
    ``grid_sample(params, grid, xz, v, t)`` (texel-aligned reads). Banded along the vertices
    (``band_start``, :mod:`warpwater.cpu_threads`)."""

    if grid_sample is None:
        def displace_surface(
            params: params_type,
            rest: wp.array(dtype=wp.vec3),
            local_to_world: wp.mat44,
            world_to_local: wp.mat44,
            t: float,
            points: wp.array(dtype=wp.vec3),
            normals: wp.array(dtype=wp.vec3),
            velocities: wp.array(dtype=wp.vec3),
            band_start: int,
        ):
            i = wp.tid() + band_start
            rw = wp.transform_point(local_to_world, rest[i])
            s = sample_func(params, wp.vec2(rw[0], rw[2]), t)
            points[i] = wp.transform_point(world_to_local, rw + s.displacement)
            if wp.static(with_normals):
                normals[i] = wp.normalize(wp.transform_vector(wp.transpose(local_to_world), wave_normal(s)))
            if wp.static(with_velocities):
                velocities[i] = wp.transform_vector(world_to_local, s.velocity)
    else:
        def displace_surface(
            params: params_type,
            grid: grid_type,
            rest: wp.array(dtype=wp.vec3),
            local_to_world: wp.mat44,
            world_to_local: wp.mat44,
            t: float,
            points: wp.array(dtype=wp.vec3),
            normals: wp.array(dtype=wp.vec3),
            velocities: wp.array(dtype=wp.vec3),
            band_start: int,
        ):
            i = wp.tid() + band_start
            rw = wp.transform_point(local_to_world, rest[i])
            s = grid_sample(params, grid, wp.vec2(rw[0], rw[2]), i, t)
            points[i] = wp.transform_point(world_to_local, rw + s.displacement)
            if wp.static(with_normals):
                normals[i] = wp.normalize(wp.transform_vector(wp.transpose(local_to_world), wave_normal(s)))
            if wp.static(with_velocities):
                velocities[i] = wp.transform_vector(world_to_local, s.velocity)

    suffix = ("_n" if with_normals else "") + ("_v" if with_velocities else "") + ("_grid" if grid_sample else "")
    displace_surface.__name__ = displace_surface.__qualname__ = f"displace_surface{suffix}"
    return wp.kernel(displace_surface, module="unique", module_options=KERNEL_OPTIONS)


VERTEX_BYTES = 4 * 12 + 8
"""Device bytes per vertex: rest, points, normals, velocities (vec3) and uv (vec2)."""
FOAM_VERTEX_BYTES = 4 + 8
"""Extra bytes per vertex for models with foam: the foam value and the world rest (x, z)."""
FACE_BYTES = 12 + 64
"""Bytes per triangle: three int32 indices, and the wp.Mesh BVH (46 B a triangle measured on the
CPU for SAH trees of 0.5M-8M triangles; 64 leaves room for the builder's scratch)."""


def surface_bytes(vertex_count: int, face_count: int, foam: bool = False, normals: bool = True,
                  velocities: bool = True) -> int:
    """Estimated device memory [bytes] of a :class:`WaterSurface` (arrays, and the BVH it builds
    when something traces it); ``normals`` / ``velocities`` False: without those arrays."""
    per_vertex = VERTEX_BYTES + (FOAM_VERTEX_BYTES if foam else 0) - (0 if normals else 12) - (0 if velocities else 12)
    return int(vertex_count) * per_vertex + int(face_count) * FACE_BYTES


@wp.kernel
def world_rest_xz(rest: wp.array(dtype=wp.vec3), local_to_world: wp.mat44, out: wp.array(dtype=wp.vec2)):
    i = wp.tid()
    p = wp.transform_point(local_to_world, rest[i])
    out[i] = wp.vec2(p[0], p[2])


def _translation_only(m: np.ndarray) -> tuple[float, float] | None:
    """(T_x, T_z) if the row-vector 4x4 ``m`` is a pure translation (exactly), else None."""
    if np.array_equal(m[:3, :3], np.eye(3)) and np.array_equal(m[:, 3], [0.0, 0.0, 0.0, 1.0]):
        return float(m[3, 0]), float(m[3, 2])
    return None


class WaterSurface:
    """A water mesh whose vertices follow a wave model; ``update(t)`` displaces it.

    Either a regular grid (``size`` [m] x ``resolution`` vertices per side, centred at ``center``
    on y = 0), or an authored mesh (``rest_points`` (V, 3) and ``faces`` (F, 3), in the frame
    given by ``local_to_world`` (4x4, row-vector convention as USD/Gf, i.e. p_world = p M)).
    With ``model=None`` the surface is static: the authored mesh as it is (``normals`` optional).

    ``outputs``: what each update computes, names of :data:`SURFACE_OUTPUTS` ("points" always;
    None = every per-vertex one that applies, "foam" only for models with foam; "bvh" builds the
    ``wp.Mesh`` now rather than on the first access to ``mesh``). The surface requires the
    matching wave outputs of its model (:meth:`~warpwater.waves.base.WaveModel.require`), so a
    surface that only writes points runs only the displacement work of an FFT ocean.

    Attributes (device arrays, length V unless noted): ``points`` [m], ``normals`` and
    ``velocities`` [m/s] (None when not in ``outputs``), ``uvs``, ``indices`` (3F int32), ``foam``
    (per-vertex foam when in ``outputs``, else None), ``mesh`` (a ``wp.Mesh`` over ``points``, built
    on first access and from then on refitted on every update; ``has_bvh`` says whether it exists).

    The memory a surface needs (:func:`surface_bytes`) is checked against the device's free
    memory before anything is allocated; a request too large is refused with a
    :class:`WarpwaterError` naming ``resolution`` (or ``rest_points``).
    """

    def __init__(self, model: WaveModel | None, size=(100.0, 100.0), resolution=(129, 129), center=(0.0, 0.0),
                 rest_points=None, faces=None, normals=None, uvs=None, local_to_world=None, device=None,
                 outputs=None, texel_reads=True):
        self.device = resolve_device(device)
        self.model = model
        if model is not None and not isinstance(model, WaveModel):
            raise WarpwaterError(f"model must be a WaveModel or None (static), got {type(model).__name__}")
        has_foam = model is not None and model.has_foam
        if outputs is None:
            wanted = frozenset(o for o in SURFACE_OUTPUTS if o != "bvh" and (o != "foam" or has_foam))
        else:
            wanted = check_surface_outputs("outputs", outputs) | {"points"}
            if "foam" in wanted and not has_foam:
                raise WarpwaterError(f"outputs: 'foam' needs a wave model with foam (the spectral ocean, a dynamic "
                                     f"layer after enable_foam()); "
                                     f"{'a static surface' if model is None else type(model).__name__} has none")
        self.outputs: frozenset = frozenset(wanted)
        """The per-vertex outputs each update computes (names of SURFACE_OUTPUTS)."""
        want_n, want_v, want_f = "normals" in wanted, "velocities" in wanted, "foam" in wanted
        d = self.device
        if rest_points is None:
            if model is None:
                raise WarpwaterError("a static water surface (model=None) needs rest_points and faces")
            size = check_positive("size", size)
            nx = check_int("resolution[0]", resolution[0], 2, 1 << 14)
            nz = check_int("resolution[1]", resolution[1], 2, 1 << 14)
            center = check_finite("center", center)
            if size.shape != (2,) or center.shape != (2,):
                raise WarpwaterError(f"size and center must be (x, z) pairs, got {size} and {center}")
            self.resolution = (nx, nz)
            self.size = (float(size[0]), float(size[1]))
            n = nx * nz
            check_memory("resolution", surface_bytes(n, 2 * (nx - 1) * (nz - 1), want_f, want_n, want_v), d,
                         f"a {nx} x {nz} vertex water surface")
            self.rest = wp.empty(n, dtype=wp.vec3, device=d)
            self.uvs = wp.empty(n, dtype=wp.vec2, device=d)
            origin = wp.vec2(float(center[0] - size[0] / 2), float(center[1] - size[1] / 2))
            spacing = wp.vec2(float(size[0]) / (nx - 1), float(size[1]) / (nz - 1))
            wp.launch(build_grid_points, n, inputs=[origin, spacing, nx, nz], outputs=[self.rest, self.uvs], device=d)
            self.indices = wp.empty(6 * (nx - 1) * (nz - 1), dtype=wp.int32, device=d)
            wp.launch(build_grid_indices, (nx - 1) * (nz - 1), inputs=[nx], outputs=[self.indices], device=d)
        else:
            rest_np = check_finite("rest_points", rest_points)
            if rest_np.ndim != 2 or rest_np.shape[1] != 3 or rest_np.shape[0] < 3:
                raise WarpwaterError(f"rest_points must have shape (V >= 3, 3), got {rest_np.shape}")
            if faces is None:
                raise WarpwaterError("rest_points given without faces (F, 3) vertex indices")
            faces = np.asarray(faces)
            if faces.ndim != 2 or faces.shape[1] != 3 or faces.size == 0:
                raise WarpwaterError(f"faces must have shape (F, 3), got {faces.shape}")
            if faces.min() < 0 or faces.max() >= rest_np.shape[0]:
                raise WarpwaterError(f"faces index vertices in [0, {rest_np.shape[0] - 1}], got range "
                                     f"[{faces.min()}, {faces.max()}]")
            check_memory("rest_points", surface_bytes(rest_np.shape[0], faces.shape[0], want_f, want_n, want_v), d,
                         f"a water surface of {rest_np.shape[0]} vertices and {faces.shape[0]} triangles")
            self.resolution = None
            self.size = None
            self.rest = wp.array(rest_np.astype(np.float32), dtype=wp.vec3, device=d)
            self.indices = wp.array(faces.astype(np.int32).ravel(), dtype=wp.int32, device=d)
            if uvs is None:
                lo, hi = rest_np[:, [0, 2]].min(0), rest_np[:, [0, 2]].max(0)
                uvs = (rest_np[:, [0, 2]] - lo) / np.maximum(hi - lo, 1e-12)
            self.uvs = wp.array(check_finite("uvs", uvs).astype(np.float32), dtype=wp.vec2, device=d)
        n = self.rest.shape[0]
        m = np.eye(4) if local_to_world is None else check_finite("local_to_world", local_to_world)
        if m.shape != (4, 4) or abs(np.linalg.det(m[:3, :3])) < 1e-12:
            raise WarpwaterError(f"local_to_world must be an invertible 4x4 matrix, got {m}")
        self._local_to_world_np = np.asarray(m, dtype=np.float64)
        # Gf matrices are row-vector (p M); Warp's transform_point is column-vector (M p)
        self.local_to_world = wp.mat44(*m.T.astype(np.float32).ravel())
        self.world_to_local = wp.mat44(*np.linalg.inv(m).T.astype(np.float32).ravel())
        self.points = wp.clone(self.rest)
        self.velocities: wp.array | None = wp.zeros(n, dtype=wp.vec3, device=d) if want_v else None
        self.normals: wp.array | None = None
        if normals is not None:
            nrm = check_finite("normals", normals)
            if nrm.shape != (n, 3):
                raise WarpwaterError(f"normals must have shape ({n}, 3), got {nrm.shape}")
            if want_n:
                self.normals = wp.array(nrm.astype(np.float32), dtype=wp.vec3, device=d)
        elif not want_n:
            pass
        elif model is None:  # a static mesh: area-weighted normals from its winding (surface/normals.py)
            self.normals = vertex_normals(self.rest, self.indices)
        else:  # the first update writes the model's normals
            self.normals = wp.full(n, wp.vec3(0.0, 1.0, 0.0), dtype=wp.vec3, device=d)
        self.foam: wp.array | None = None
        """Per-vertex foam coverage in [0, 1] when "foam" is in ``outputs``, else None."""
        if want_f:
            self.foam = wp.zeros(n, dtype=float, device=d)
            self._rest_xz = wp.empty(n, dtype=wp.vec2, device=d)
            wp.launch(world_rest_xz, n, inputs=[self.rest, self.local_to_world], outputs=[self._rest_xz], device=d)
        if not isinstance(texel_reads, (bool, np.bool_)):
            raise WarpwaterError(f"texel_reads must be True or False, got {texel_reads!r}")
        self.texel_grid = None
        """The model's texel grid (e.g. :class:`~warpwater.waves.ocean_maps.TexelGrid`) when this
        regular grid's vertices sit on the model's texels and ``texel_reads``: each update then
        reads those texels directly instead of bilinear taps (same values, module ocean_maps);
        else None."""
        if texel_reads and rest_points is None and getattr(model, "sample_grid", None) is not None:
            translation = _translation_only(m)
            if translation is not None:
                origin = [float(center[0]) - float(size[0]) / 2 + translation[0],
                          float(center[1]) - float(size[1]) / 2 + translation[1]]
                spacing = [float(size[0]) / (nx - 1), float(size[1]) / (nz - 1)]
                self.texel_grid = model.texel_grid(origin, spacing, nx, d)
        if model is not None:
            model.require([WAVE_OUTPUT_OF[o] for o in wanted])
        self._mesh: wp.Mesh | None = None
        if "bvh" in wanted:
            self.mesh  # noqa: B018 (built now; refitted on every update)
        self.time: float | None = None

    @property
    def vertex_count(self) -> int:
        return self.rest.shape[0]

    @property
    def face_count(self) -> int:
        return self.indices.shape[0] // 3

    @property
    def has_bvh(self) -> bool:
        """Whether the ``wp.Mesh`` BVH has been built (by a first access to :attr:`mesh`)."""
        return self._mesh is not None

    @property
    def mesh(self) -> wp.Mesh:
        """``wp.Mesh`` over :attr:`points` (and :attr:`velocities` when computed) for ray queries:
        built on first access (a SAH tree, ``RAY_BVH``); once built, every :meth:`update` refits it."""
        if self._mesh is None:
            self._mesh = wp.Mesh(points=self.points, indices=self.indices, velocities=self.velocities,
                                 bvh_constructor=RAY_BVH)
        return self._mesh

    @property
    def texel_aligned(self) -> bool:
        """Whether updates read the model's texels directly (the fast path, :attr:`texel_grid`)."""
        return self.texel_grid is not None

    def update(self, t: float) -> "WaterSurface":
        """Displace every vertex to time ``t`` [s] (the outputs of :attr:`outputs`); refit the BVH
        if one was built. CPU launches are banded across threads (:mod:`warpwater.cpu_threads`)."""
        t = float(check_finite("t", t))
        if self.model is not None:
            model, d = self.model, self.device
            model.update(t, d)
            want_n, want_v = self.normals is not None, self.velocities is not None
            grid = self.texel_grid
            if grid is None:
                kernel = displace_surface_kernel(model.Params, model.sample, want_n, want_v)
                head = [model.params(d)]
            else:
                kernel = displace_surface_kernel(model.Params, model.sample, want_n, want_v, model.GridParams,
                                                 model.sample_grid)
                head = [model.params(d), grid]
            tau = model.kernel_time(t, d)  # local time: phases re-anchored in float64
            launch(kernel, self.vertex_count, device=d,
                   inputs=head + [self.rest, self.local_to_world, self.world_to_local, tau],
                   outputs=[self.points, self.normals, self.velocities])
            if self.foam is not None:
                if grid is None:
                    model.foam_at(self._rest_xz, self.foam)
                else:
                    model.foam_on_grid(grid, self._rest_xz, self.foam)
            if self._mesh is not None:
                self._mesh.refit()
        self.time = t
        return self

    def faces_numpy(self) -> np.ndarray:
        return self.indices.numpy().reshape(-1, 3)
