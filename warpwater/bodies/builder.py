"""BodyBuilder: collect floating rigid bodies on the host, then ``finalize`` to a BodyModel.

    builder = BodyBuilder()
    crate = builder.add_box((0.5, 0.3, 0.5), density=600.0, position=(0.0, 0.5, 0.0))
    model = builder.finalize(device="cuda:0")
    s0, s1 = model.state(), model.state()
"""

import numpy as np
import warp as wp

from ..core import WarpwaterError, check_finite, check_positive, resolve_device
from . import hull, shapes
from .model import BodyModel

DEFAULT_LINEAR_DRAG = 1.0
"""lambda_1 [1/s]: a neutrally buoyant, fully submerged body loses velocity at this rate."""
DEFAULT_QUADRATIC_DRAG = 0.5
"""lambda_2 [1/m]: 0.5 corresponds to a drag coefficient C_d = 1 on a 1 m cube."""
DEFAULT_ANGULAR_DRAG = 1.0
"""lambda_3 [1/s]: angular damping rate of a fully submerged body."""


def _quat(name: str, value) -> np.ndarray:
    q = check_finite(name, value)
    if q.shape != (4,):
        raise WarpwaterError(f"{name} must be a quaternion (x, y, z, w), got shape {q.shape}")
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise WarpwaterError(f"{name} must be a non-zero quaternion (x, y, z, w), got {q.tolist()} (length {norm:g})")
    return q / norm


def _vec3(name: str, value) -> np.ndarray:
    v = check_finite(name, value)
    if v.shape != (3,):
        raise WarpwaterError(f"{name} must be a 3-vector, got shape {v.shape}")
    return v


def _quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate v by unit quaternion q = (x, y, z, w): v + 2 w (u x v) + 2 u x (u x v)."""
    u, w = q[:3], q[3]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class BodyBuilder:
    """Host-side lists of rigid bodies; every ``add_*`` returns the new body's index.

    Each body takes exactly one of ``density`` [kg/m^3] or ``mass`` [kg] (the other is
    derived from the exact shape volume). Common keyword arguments:

    * ``position`` [m]: where the body frame origin goes (the centre of mass, except for
      :meth:`add_mesh`, where it places the mesh's own origin);
    * ``orientation``: quaternion (x, y, z, w), normalised here;
    * ``samples_per_axis`` (int or 3 ints, default 4) or ``sample_count`` (target number of
      grid cells): resolution of the sampling grid over the bounding box, which carries a box's
      buoyancy and every body's drag (spheres, capsules and meshes float on their hull triangles,
      ``hull.py``, tessellated from measured errors: draft within 5 mm, heave period within 2.5%);
    * ``linear_velocity`` [m/s], ``angular_velocity`` [rad/s]: initial world-frame velocity;
    * ``linear_drag`` lambda_1 [1/s], ``quadratic_drag`` lambda_2 [1/m], ``angular_drag``
      lambda_3 [1/s]: see ``buoyancy.py`` for the force laws;
    * ``name``: optional label kept in ``BodyModel.body_name``.
    """

    def __init__(self):
        self._bodies: list[dict] = []

    @property
    def body_count(self) -> int:
        return len(self._bodies)

    # -- shapes -------------------------------------------------------------------------------
    def add_box(self, half_extents, density=None, mass=None, **options) -> int:
        """Box with half extents (hx, hy, hz) [m]; sampled exactly by n_x n_y n_z equal cells."""
        he = shapes.check_size("half_extents", half_extents, (3,))
        opts = self._options(density, mass, options)
        volume, unit_inertia = shapes.box_properties(he)
        counts = shapes.grid_counts(2.0 * he, opts.pop("samples_per_axis"), opts.pop("sample_count"))
        points, volumes, cell = shapes.sample_shape(shapes.SHAPE_BOX, -he, he, counts, exact_volume=volume)
        shape = {"type": "box", "half_extents": tuple(float(x) for x in he)}
        return self._append(shape, volume, unit_inertia, points, volumes, cell, 2.0 * he, np.zeros(3), opts)

    def add_sphere(self, radius, density=None, mass=None, **options) -> int:
        """Sphere of ``radius`` [m]."""
        r = float(shapes.check_size("radius", radius, ()))
        opts = self._options(density, mass, options)
        volume, unit_inertia = shapes.sphere_properties(r)
        ext = np.full(3, 2.0 * r)
        counts = shapes.grid_counts(ext, opts.pop("samples_per_axis"), opts.pop("sample_count"))
        points, volumes, cell = shapes.sample_shape(shapes.SHAPE_SPHERE, -ext / 2, ext / 2, counts, radius=r,
                                                    exact_volume=volume)
        shape = {"type": "sphere", "radius": r}
        return self._append(shape, volume, unit_inertia, points, volumes, cell, ext, np.zeros(3), opts,
                            hull.sphere_hull(r))

    def add_capsule(self, radius, half_height, density=None, mass=None, **options) -> int:
        """Capsule along the local Y axis: cylinder of ``radius`` [m] and length 2 ``half_height`` [m]
        between two hemispherical caps (total length 2 (half_height + radius))."""
        r = float(shapes.check_size("radius", radius, ()))
        h = float(shapes.check_size("half_height", half_height, ()))
        opts = self._options(density, mass, options)
        volume, unit_inertia = shapes.capsule_properties(r, h)
        ext = np.array([2.0 * r, 2.0 * (h + r), 2.0 * r])
        counts = shapes.grid_counts(ext, opts.pop("samples_per_axis"), opts.pop("sample_count"))
        points, volumes, cell = shapes.sample_shape(shapes.SHAPE_CAPSULE, -ext / 2, ext / 2, counts, radius=r,
                                                    half_height=h, exact_volume=volume)
        shape = {"type": "capsule", "radius": r, "half_height": h}
        return self._append(shape, volume, unit_inertia, points, volumes, cell, ext, np.zeros(3), opts,
                            hull.capsule_hull(r, h))

    def add_mesh(self, vertices, faces, density=None, mass=None, **options) -> int:
        """Closed triangle mesh: ``vertices`` (V, 3) [m], ``faces`` (F, 3) vertex indices, wound
        counter-clockwise seen from outside. Volume, centre of mass and inertia come from
        trimesh (imported here); samples from a generalised-winding-number inside test."""
        opts = self._options(density, mass, options)
        tm = shapes.load_mesh(vertices, faces)
        volume = float(tm.volume)
        com = np.asarray(tm.center_mass, dtype=np.float64)
        # trimesh uses density 1, so tm.mass == tm.volume; inertia about the centre of mass
        unit_inertia = np.asarray(tm.moment_inertia, dtype=np.float64) * (volume / float(tm.mass))
        local = np.asarray(tm.vertices, dtype=np.float64) - com
        lower, upper = local.min(axis=0), local.max(axis=0)
        counts = shapes.grid_counts(upper - lower, opts.pop("samples_per_axis"), opts.pop("sample_count"))
        mesh = wp.Mesh(points=wp.array(local.astype(np.float32), dtype=wp.vec3, device="cpu"),
                       indices=wp.array(np.asarray(tm.faces, dtype=np.int32).ravel(), dtype=wp.int32, device="cpu"),
                       support_winding_number=True)
        points, volumes, cell = shapes.sample_shape(shapes.SHAPE_MESH, lower, upper, counts, mesh=mesh,
                                                    exact_volume=volume)
        shape = {"type": "mesh", "vertices": np.asarray(tm.vertices, dtype=np.float64),
                 "faces": np.asarray(tm.faces, dtype=np.int64)}
        return self._append(shape, volume, unit_inertia, points, volumes, cell, upper - lower, com, opts,
                            (local, np.asarray(tm.faces, dtype=np.int64)))

    def add_samples(self, points, volumes, cell_size=None, density=None, mass=None, inertia=None,
                    **options) -> int:
        """A body given directly by its buoyancy samples (e.g. from another engine's shapes).

        Args:
            points: (N, 3) sample centres [m] in the body frame, whose origin is the centre
                of mass (the samples' volume centroid may differ: a ballasted hull).
            volumes: (N,) sample volumes [m^3], > 0; the body volume V is their sum.
            cell_size: size [m] of the cuboid each sample stands for (a number or 3 numbers,
                body axes); default: cubes of the mean sample volume.
            density, mass: exactly one; mass = density V.
            inertia: (3, 3) inertia about the centre of mass in the body frame [kg m^2]; default:
                the samples as point masses m V_i / V plus each cell's own cuboid inertia.
        """
        pts = check_finite("points", points)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
            raise WarpwaterError(f"points must have shape (N, 3) with N >= 1, got {pts.shape}")
        vol = check_positive("volumes", volumes)
        if vol.shape != (pts.shape[0],):
            raise WarpwaterError(f"volumes must have shape ({pts.shape[0]},) like points, got {vol.shape}")
        if cell_size is None:
            cell = np.full(3, float(np.mean(vol)) ** (1.0 / 3.0))
        else:
            cell = np.broadcast_to(check_positive("cell_size", cell_size), (3,)).astype(np.float64)
        opts = self._options(density, mass, options)
        for key in ("samples_per_axis", "sample_count"):
            if opts.pop(key) is not None:
                raise WarpwaterError(f"{key} does not apply to add_samples (the samples are given)")
        volume = float(vol.sum())
        m = opts["mass"] if opts["mass"] is not None else opts["density"] * volume
        if inertia is None:
            w = vol / volume
            r2 = np.sum(pts * pts, axis=1)
            own = np.diag([cell[1] ** 2 + cell[2] ** 2, cell[0] ** 2 + cell[2] ** 2, cell[0] ** 2 + cell[1] ** 2]) / 12.0
            unit = (w[:, None, None] * (r2[:, None, None] * np.eye(3) - pts[:, :, None] * pts[:, None, :])).sum(0) + own
            inertia = unit * m
        inertia = check_finite("inertia", inertia)
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T, rtol=1e-6, atol=1e-12 * abs(inertia).max()) \
                or np.linalg.eigvalsh(0.5 * (inertia + inertia.T)).min() <= 0.0:
            raise WarpwaterError(f"inertia must be a symmetric positive definite (3, 3) matrix [kg m^2], got "
                                 f"{inertia.tolist()}")
        extent = (pts.max(axis=0) - pts.min(axis=0)) + cell
        shape = {"type": "samples"}
        return self._append(shape, volume, inertia * (volume / m), pts.copy(), vol.copy(), cell, extent,
                            np.zeros(3), opts)

    # -- common part --------------------------------------------------------------------------
    _DEFAULTS = {
        "position": (0.0, 0.0, 0.0), "orientation": (0.0, 0.0, 0.0, 1.0),
        "linear_velocity": (0.0, 0.0, 0.0), "angular_velocity": (0.0, 0.0, 0.0),
        "linear_drag": DEFAULT_LINEAR_DRAG, "quadratic_drag": DEFAULT_QUADRATIC_DRAG,
        "angular_drag": DEFAULT_ANGULAR_DRAG, "name": None, "samples_per_axis": None, "sample_count": None,
    }

    def _options(self, density, mass, options) -> dict:
        """Validate the keyword options common to every shape (before any sampling work)."""
        unknown = sorted(set(options) - set(self._DEFAULTS))
        if unknown:
            raise WarpwaterError(
                f"unknown body option(s) {unknown}; allowed: density, mass, {', '.join(self._DEFAULTS)}")
        opts = {**self._DEFAULTS, **options}
        if (density is None) == (mass is None):
            raise WarpwaterError(
                f"give exactly one of density [kg/m^3] or mass [kg], got density={density!r}, mass={mass!r}")
        opts["density"] = None if density is None else float(check_positive("density", density))
        opts["mass"] = None if mass is None else float(check_positive("mass", mass))
        opts["orientation"] = _quat("orientation", opts["orientation"])
        for key in ("position", "linear_velocity", "angular_velocity"):
            opts[key] = _vec3(key, opts[key])
        for key in ("linear_drag", "quadratic_drag", "angular_drag"):
            opts[key] = float(check_positive(key, opts[key], allow_zero=True))
        if opts["name"] is not None and not isinstance(opts["name"], str):
            raise WarpwaterError(f"name must be a string or None, got {opts['name']!r}")
        return opts

    def _append(self, shape, volume, unit_inertia, points, volumes, cell, extent, com, opts, hull_mesh=None) -> int:
        if opts["density"] is not None:
            density = opts["density"]
            mass = density * volume
        else:
            mass = opts["mass"]
            density = mass / volume
        q = opts["orientation"]
        com = np.asarray(com, dtype=np.float64)
        body = {
            "shape": shape, "name": opts["name"], "volume": volume, "mass": mass, "density": density,
            "inertia": unit_inertia * density,
            "points": points, "volumes": volumes, "cell": cell,
            # closed surface (body-frame vertices, faces) carrying the buoyancy (hull.py); None: the samples do
            "hull": hull_mesh,
            "waterplane_bound": shapes.waterplane_area_bound(extent),
            "com": com,
            # `position` places the shape's own origin; the body frame (centre of mass) is R com from it
            "position": opts["position"] + _quat_rotate(q, com),
            "orientation": q,
            "linear_velocity": opts["linear_velocity"],
            "angular_velocity": opts["angular_velocity"],
            "linear_drag": opts["linear_drag"],
            "quadratic_drag": opts["quadratic_drag"],
            "angular_drag": opts["angular_drag"],
        }
        self._bodies.append(body)
        return len(self._bodies) - 1

    # -- finalize -----------------------------------------------------------------------------
    def finalize(self, device=None) -> BodyModel:
        """Move everything to ``device`` and return the static :class:`BodyModel`."""
        device = resolve_device(device)
        bodies = self._bodies
        model = BodyModel(device)
        nb = len(bodies)
        counts = np.array([len(b["volumes"]) for b in bodies], dtype=np.int64)
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        model.body_count = nb
        model.sample_count = int(start[-1])

        def col(key, shape=()):
            if nb == 0:
                return np.zeros((0, *shape), dtype=np.float64)
            return np.array([b[key] for b in bodies], dtype=np.float64).reshape(nb, *shape)

        mass = col("mass")
        inertia = col("inertia", (3, 3))
        inv_inertia = np.linalg.inv(inertia) if nb else inertia

        def arr(values, dtype):
            return wp.array(np.asarray(values, dtype=np.float32), dtype=dtype, device=device)

        model.body_mass = arr(mass, float)
        model.body_inv_mass = arr(1.0 / mass if nb else mass, float)
        model.body_inertia = arr(inertia, wp.mat33)
        model.body_inv_inertia = arr(inv_inertia, wp.mat33)
        model.body_volume = arr(col("volume"), float)
        model.body_cell_size = arr(col("cell", (3,)), wp.vec3)
        model.body_linear_drag = arr(col("linear_drag"), float)
        model.body_quadratic_drag = arr(col("quadratic_drag"), float)
        model.body_angular_drag = arr(col("angular_drag"), float)
        model.body_sample_start = wp.array(start, dtype=wp.int32, device=device)
        model.body_world = wp.zeros(nb, dtype=wp.int32, device=device)

        if nb:
            points = np.concatenate([b["points"] for b in bodies])
            volumes = np.concatenate([b["volumes"] for b in bodies])
        else:
            points, volumes = np.zeros((0, 3)), np.zeros(0)
        model.sample_body = wp.array(np.repeat(np.arange(nb, dtype=np.int32), counts), dtype=wp.int32, device=device)
        model.sample_point = arr(points, wp.vec3)
        model.sample_volume = arr(volumes, float)

        _finalize_hulls(model, bodies, device)

        pose = np.concatenate([col("position", (3,)), col("orientation", (4,))], axis=1)
        twist = np.concatenate([col("linear_velocity", (3,)), col("angular_velocity", (3,))], axis=1)
        model.body_q = arr(pose, wp.transform)
        model.body_qd = arr(twist, wp.spatial_vector)

        model.body_name = [b["name"] for b in bodies]
        model.body_shape = [dict(b["shape"]) for b in bodies]
        model.body_com_offset = col("com", (3,))
        model.host_mass = mass
        model.host_volume = col("volume")
        model.host_waterplane_bound = col("waterplane_bound")
        model.host_linear_drag = col("linear_drag")
        model.host_angular_drag = col("angular_drag")
        return model


def _finalize_hulls(model, bodies, device) -> None:
    """Concatenate the bodies' hull meshes (``hull.py``) into the model's ``hull_*`` arrays."""
    verts, vbody, tris, tbody, flag = [], [], [], [], []
    offset = 0
    for b, body in enumerate(bodies):
        flag.append(0 if body["hull"] is None else 1)
        if body["hull"] is None:
            continue
        v, f = body["hull"]
        verts.append(np.asarray(v, dtype=np.float64))
        vbody.append(np.full(len(v), b, dtype=np.int32))
        tris.append(np.asarray(f, dtype=np.int64) + offset)
        tbody.append(np.full(len(f), b, dtype=np.int32))
        offset += len(v)
    cat = (lambda xs, shape, dt: np.concatenate(xs).astype(dt) if xs else np.zeros(shape, dtype=dt))
    v = cat(verts, (0, 3), np.float32)
    model.hull_vertex = wp.array(v, dtype=wp.vec3, device=device)
    model.hull_vertex_body = wp.array(cat(vbody, 0, np.int32), dtype=wp.int32, device=device)
    model.hull_triangle = wp.array(cat(tris, (0, 3), np.int32), dtype=wp.vec3i, device=device)
    model.hull_triangle_body = wp.array(cat(tbody, 0, np.int32), dtype=wp.int32, device=device)
    model.body_hull = wp.array(np.asarray(flag, dtype=np.int32), dtype=wp.int32, device=device)
    model.hull_vertex_count = len(v)
    model.hull_triangle_count = int(sum(len(f) for f in tris))
    model.hull_r = wp.zeros(len(v), dtype=wp.vec3, device=device)
    model.hull_depth = wp.zeros(len(v), dtype=float, device=device)
    model.host_hull_triangles = np.array([0 if body["hull"] is None else len(body["hull"][1]) for body in bodies],
                                         dtype=np.int64)


__all__ = ["BodyBuilder", "DEFAULT_LINEAR_DRAG", "DEFAULT_QUADRATIC_DRAG", "DEFAULT_ANGULAR_DRAG"]
