"""Plain-data descriptions of floating bodies and of their solver, as scenes hold them.

A :class:`BodySpec` is what a scene (``warpwater.scene.Scene.bodies``) or a USD stage
(``warpwater.io.usd_physics``) says about one body; ``spec.add_to(builder)`` turns it into a
:class:`~warpwater.bodies.builder.BodyBuilder` call. :class:`BodySolverSettings` holds the
solver options and the drag defaults for bodies that leave theirs unset.

Pose convention: ``position`` and ``orientation`` place the **shape frame**: for a box,
sphere or capsule its centre (= centre of mass), for a mesh the mesh's own origin. A capsule's
axis is the shape frame's local Y. This is also the frame warpwater writes as the body prim's
transform in USD.
"""

from dataclasses import dataclass

import numpy as np

from ..core import GRAVITY, WATER_DENSITY, WarpwaterError, check_finite, check_int, check_positive
from .dry_volume import check_dry_volume
from .builder import DEFAULT_ANGULAR_DRAG, DEFAULT_LINEAR_DRAG, DEFAULT_QUADRATIC_DRAG, BodyBuilder

SHAPES = ("box", "sphere", "capsule", "mesh")
"""Shape names a :class:`BodySpec` accepts."""

DRAG_FIELDS = ("linear_drag", "quadratic_drag", "angular_drag")


@dataclass
class BodySpec:
    """One rigid body floating on the water.

    Exactly one of ``density`` [kg/m^3] or ``mass`` [kg]. Size fields by shape: box
    ``half_extents`` (3) [m]; sphere ``radius`` [m]; capsule ``radius`` and ``half_height``
    (half the cylinder length) [m]; mesh ``vertices`` (V, 3) [m] and ``faces`` (F, 3)
    (closed, outward wound). Drag fields left ``None`` take :class:`BodySolverSettings`'
    defaults (or the builder's).
    """

    shape: str
    density: float | None = None
    mass: float | None = None
    half_extents: tuple[float, float, float] | None = None
    radius: float | None = None
    half_height: float | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Shape frame origin in world [m] (box/sphere/capsule: centre; mesh: the mesh's origin)."""
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    """Shape frame rotation, quaternion (x, y, z, w)."""
    linear_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial velocity of the centre of mass, world frame [m/s]."""
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial angular velocity, world frame [rad/s]."""
    linear_drag: float | None = None
    quadratic_drag: float | None = None
    angular_drag: float | None = None
    samples_per_axis: int | tuple[int, int, int] | None = None
    sample_count: int | None = None
    name: str | None = None
    prim_path: str | None = None
    """USD prim of the body (the rigid body Xform); None: ``/World/Bodies/<name>``."""
    collider_name: str = "Collision"
    """Name of the collision-shape child prim written below ``prim_path``."""
    color: tuple[float, float, float] = (0.55, 0.38, 0.2)
    """``displayColor`` written on the collision shape (linear RGB in [0, 1])."""
    dry_volume: tuple | None = None
    """(vertices (V, 3) [m], faces (F, 3)): closed mesh in the shape frame kept free of water, the
    hull's interior (``bodies/dry_volume.py``; USD ``rel warpwater:dryVolume``); None: none."""
    dry_volume_prim: str | None = None
    """USD Mesh prim the dry volume was read from (for messages and for writing the rel back)."""

    def shape_options(self) -> dict:
        """Positional size arguments of the matching ``BodyBuilder.add_*`` call."""
        if self.shape not in SHAPES:
            raise WarpwaterError(f"body shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        need = {"box": ("half_extents",), "sphere": ("radius",), "capsule": ("radius", "half_height"),
                "mesh": ("vertices", "faces")}[self.shape]
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise WarpwaterError(f"a {self.shape} body needs {', '.join(need)}; missing {', '.join(missing)}")
        return {k: getattr(self, k) for k in need}

    def add_to(self, builder: BodyBuilder, settings: "BodySolverSettings | None" = None) -> int:
        """Add this body to ``builder`` (validating everything); return its index."""
        sizes = self.shape_options()
        drags = {}
        for key in DRAG_FIELDS:
            value = getattr(self, key)
            if value is None and settings is not None:
                value = getattr(settings, key)
            if value is not None:
                drags[key] = value
        options = dict(position=self.position, orientation=self.orientation, linear_velocity=self.linear_velocity,
                       angular_velocity=self.angular_velocity, samples_per_axis=self.samples_per_axis,
                       sample_count=self.sample_count, name=self.name, **drags)
        if self.dry_volume is not None:
            where = f"dry volume {self.dry_volume_prim}" if self.dry_volume_prim else \
                f"body {self.name or self.prim_path or ''} dry_volume".replace("  ", " ")
            options["dry_volume"] = check_dry_volume(self.dry_volume, where)
        add = {"box": builder.add_box, "sphere": builder.add_sphere, "capsule": builder.add_capsule,
               "mesh": builder.add_mesh}[self.shape]
        return add(*sizes.values(), density=self.density, mass=self.mass, **options)

    def triangle_mesh(self, segments: int = 16):
        """A closed triangle mesh of the shape in its shape frame: (points (V, 3), faces (F, 3)),
        counter-clockwise seen from outside (for drawing; capsules along local Y)."""
        if self.shape == "mesh":
            return np.asarray(self.vertices, np.float64), np.asarray(self.faces, np.int32)
        if self.shape == "box":
            h = np.asarray(self.half_extents, np.float64)
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float64) * h
            quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
            faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
            return corners, np.asarray(faces, np.int32)
        r = float(self.radius)
        half = float(self.half_height or 0.0) if self.shape == "capsule" else 0.0
        rings = segments // 2
        pts = []
        for i in range(rings + 1):  # latitude rings from +Y to -Y, split at the equator for capsules
            phi = np.pi * i / rings
            y = r * np.cos(phi) + (half if i <= rings // 2 else -half)
            for j in range(segments):
                th = 2 * np.pi * j / segments
                pts.append((r * np.sin(phi) * np.cos(th), y, r * np.sin(phi) * np.sin(th)))
        faces = []
        for i in range(rings):
            for j in range(segments):
                a, b = i * segments + j, i * segments + (j + 1) % segments
                c, d = a + segments, b + segments
                faces += [(a, b, c), (b, d, c)]
        return np.asarray(pts, np.float64), np.asarray(faces, np.int32)

    def validate(self) -> None:
        """Run every check ``add_to`` runs (including a mesh's watertightness) on a scratch builder."""
        self.add_to(BodyBuilder())


@dataclass
class BodySolverSettings:
    """Options of the :class:`~warpwater.bodies.integrator.BodySolver` a scene steps its bodies
    with, plus drag defaults for bodies that leave theirs unset.

    ``simulate`` calls ``solver.step(model, water, s0, s1, dt=1/fps, t)`` once per frame; the
    solver runs ``max(substeps, auto)`` substeps, where *auto* keeps every body inside the
    stability bound (docs/bodies.md).
    """

    substeps: int = 4
    """Minimum substeps per frame (>= 1)."""
    max_substeps: int = 256
    """A frame needing more substeps than this is refused (the error gives the largest fps-safe dt)."""
    max_rate_dt: float = 0.5
    """Largest substep times fastest body rate (semi-implicit Euler diverges at 2)."""
    water_density: float = WATER_DENSITY
    """rho [kg/m^3]."""
    gravity: float = GRAVITY
    """g [m/s^2], along -Y."""
    linear_drag: float = DEFAULT_LINEAR_DRAG
    """Default lambda_1 [1/s] for bodies without their own."""
    quadratic_drag: float = DEFAULT_QUADRATIC_DRAG
    """Default lambda_2 [1/m]."""
    angular_drag: float = DEFAULT_ANGULAR_DRAG
    """Default lambda_3 [1/s]."""

    def validate(self) -> None:
        check_int("body_solver.substeps", self.substeps, 1, 100000)
        check_int("body_solver.max_substeps", self.max_substeps, 1, 1000000)
        check_positive("body_solver.water_density", self.water_density)
        check_positive("body_solver.gravity", self.gravity, allow_zero=True)
        for key in DRAG_FIELDS:
            check_positive(f"body_solver.{key}", getattr(self, key), allow_zero=True)
        rate = float(check_finite("body_solver.max_rate_dt", self.max_rate_dt))
        if not 0.0 < rate < 2.0:
            raise WarpwaterError(f"body_solver.max_rate_dt must be in (0, 2), got {self.max_rate_dt!r}")

    def make_solver(self):
        """The :class:`~warpwater.bodies.integrator.BodySolver` these settings describe."""
        from .integrator import BodySolver

        self.validate()
        return BodySolver(substeps=self.substeps, water_density=self.water_density, gravity=self.gravity,
                          max_rate_dt=self.max_rate_dt, max_substeps=self.max_substeps)

    def to_attributes(self) -> dict:
        """``warpwater:`` attributes written on the USD physics scene prim."""
        return {"substeps": int(self.substeps), "max_substeps": int(self.max_substeps),
                "max_rate_dt": float(self.max_rate_dt), "water_density": float(self.water_density),
                "linear_drag": float(self.linear_drag), "quadratic_drag": float(self.quadratic_drag),
                "angular_drag": float(self.angular_drag)}


def build_bodies(specs, settings: BodySolverSettings | None = None, device=None):
    """A :class:`~warpwater.bodies.model.BodyModel` holding ``specs`` in order."""
    builder = BodyBuilder()
    for spec in specs:
        spec.add_to(builder, settings)
    return builder.finalize(device)


__all__ = ["BodySpec", "BodySolverSettings", "SHAPES", "build_bodies"]
