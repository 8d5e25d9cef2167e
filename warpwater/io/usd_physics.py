"""Floating rigid bodies in USD through the UsdPhysics schema: read them into
:class:`~warpwater.bodies.spec.BodySpec`, write them with time-sampled transforms.

Reading (:func:`read_bodies`, :func:`read_body_solver`; layout in docs/bodies.md, "USD"):

* a **body** is a prim with ``PhysicsRigidBodyAPI`` (``physics:rigidBodyEnabled`` false: skipped;
  kinematic bodies are refused). Its one **collision shape** is the body prim itself or a
  descendant carrying ``PhysicsCollisionAPI``: a ``Cube`` (half extents = size / 2 * scale), a
  ``Sphere`` (radius * scale; uniform scale only), a ``Capsule`` (radius, height = cylinder length,
  ``axis`` X/Y/Z; uniform scale only) or a closed triangle ``Mesh`` (points scaled in its own axes);
* the collision shape's world transform at the earliest time, in warpwater's world (M S, see
  :class:`~warpwater.io.usd_stage.StageUnits`: Z-up stages turn to Y-up, lengths to metres),
  gives the initial pose and the sizes;
* mass: ``physics:mass`` on the body, else on the collider, else ``physics:density`` on the
  collider, else on the body (``PhysicsMassAPI``; the UsdPhysics precedence); masses are scaled
  by the stage's ``kilogramsPerUnit``, densities by kilogramsPerUnit / metersPerUnit^3. Zero means
  "not authored" (UsdPhysics); at least one must be > 0. Authored centre of mass and inertia are
  ignored: both come from the shape;
* ``physics:velocity`` [units/s] and ``physics:angularVelocity`` [deg/s] (both in the parent's
  frame) give the initial velocity of the centre of mass;
* optional ``warpwater:linear_drag``, ``warpwater:quadratic_drag`` [1/unit], ``warpwater:angular_drag``,
  ``warpwater:samples_per_axis`` (int or int3), ``warpwater:sample_count`` on the body prim;
* optional ``rel warpwater:dryVolume`` on the body prim: its dry volume (:mod:`~warpwater.io.usd_dry_volume`);
* solver settings from the first ``PhysicsScene`` prim: ``physics:gravityMagnitude`` [units/s^2]
  and ``physics:gravityDirection`` (must point down the stage's up axis) plus ``warpwater:substeps``,
  ``max_substeps``, ``max_rate_dt``, ``water_density`` [kg/unit^3 per kilogramsPerUnit] and default
  drags (units: :mod:`~warpwater.io.usd_units`).

Writing (:class:`BodyPrimWriter`): per body an ``Xform`` with ``PhysicsRigidBodyAPI`` and
``PhysicsMassAPI`` whose ``xformOp:translate`` (double3) and ``xformOp:orient`` (quatd) hold the
shape-frame pose as a default (the initial pose) and one time sample per frame, and one child
collision shape with ``PhysicsCollisionAPI``; plus ``/World/PhysicsScene``.

``pxr`` is imported inside functions only.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np

from ..bodies.spec import BodySolverSettings, BodySpec
from ..core import GRAVITY, WarpwaterError, _fmt, check_finite
from .usd_conventions import MODEL_ATTRIBUTE, NAMESPACE, check_color, python_attribute_value
from .usd_dry_volume import author_dry_volume, read_dry_volume
from .usd_stage import StageUnits, open_stage, stage_units
from .usd_units import BODY_UNITS, SOLVER_UNITS, convert_attributes, unknown_name_message

BODY_ATTRIBUTES = ("linear_drag", "quadratic_drag", "angular_drag", "samples_per_axis", "sample_count")
"""``warpwater:<name>`` attributes a body prim may carry."""

SOLVER_ATTRIBUTES = tuple(BodySolverSettings().to_attributes())
"""``warpwater:<name>`` attributes the physics scene prim may carry."""

PHYSICS_SCENE_PATH = "/World/PhysicsScene"
BODIES_ROOT = "/World/Bodies"

_HOW_TO_MARK = ('a floating body needs the UsdPhysics schema, e.g. in .usda: def Xform "Crate" '
                '(prepend apiSchemas = ["PhysicsRigidBodyAPI", "PhysicsMassAPI"]) { float physics:density = 500 '
                '... def Cube "Collision" (prepend apiSchemas = ["PhysicsCollisionAPI"]) { ... } } '
                "(see docs/bodies.md, USD)")

_SCALE_TOL = 1e-5


# --------------------------------------------------------------------------------------------
# small numpy helpers (host-side conversion at the file edge)


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (column convention, v' = R v)."""
    tr = np.trace(r)
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b of quaternions (x, y, z, w)."""
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), [aw * bw - av @ bv]])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4) = (x, y, z, w)."""
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


# capsule axis -> rotation taking warpwater's capsule axis (local Y) onto it
_S = math.sqrt(0.5)
_CAPSULE_AXIS_QUAT = {"X": np.array([0.0, 0.0, -_S, _S]), "Y": np.array([0.0, 0.0, 0.0, 1.0]),
                      "Z": np.array([_S, 0.0, 0.0, _S])}


def shape_frame_poses(body_q: np.ndarray, com_offset: np.ndarray) -> np.ndarray:
    """Shape-frame poses (N, 7) from centre-of-mass poses ``BodyState.body_q`` (N, 7):
    x_shape = x_com - R com (``BodyModel.body_com_offset``; zero but for meshes)."""
    body_q = np.asarray(body_q, dtype=np.float64).reshape(-1, 7)
    out = body_q.copy()
    out[:, :3] -= quat_rotate(body_q[:, 3:], np.asarray(com_offset, dtype=np.float64).reshape(-1, 3))
    return out


# --------------------------------------------------------------------------------------------
# reading


def _stage(stage_or_path):
    """(stage, path, StageUnits)."""
    from pxr import Usd

    if isinstance(stage_or_path, Usd.Stage):
        stage, path = stage_or_path, stage_or_path.GetRootLayer().identifier
    else:
        path = os.fspath(stage_or_path)
        stage = open_stage(path)
    return stage, path, stage_units(stage, path)


def _authored(prim, name):
    attr = prim.GetAttribute(name)
    if not attr or not attr.HasAuthoredValue():
        return None
    from pxr import Usd

    value = attr.Get(Usd.TimeCode.EarliestTime())
    return value


def _positive_or_none(where: str, name: str, value):
    """An authored mass/density: None if unauthored or 0 (UsdPhysics: 0 = not specified)."""
    if value is None:
        return None
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise WarpwaterError(f"{where}: {name} must be a finite value > 0 (0 = not specified), got {v!r}")
    return v if v > 0.0 else None


def _mass_of(body_prim, collider, units: StageUnits):
    """(density, mass): exactly one set, by the UsdPhysics precedence (module docstring)."""
    from pxr import UsdPhysics

    found = {}
    for prim, who in ((body_prim, "body"), (collider, "collider")):
        for name in ("physics:mass", "physics:density"):
            value = _positive_or_none(f"USD prim {prim.GetPath()}", name, _authored(prim, name))
            if value is not None:
                if not prim.HasAPI(UsdPhysics.MassAPI):
                    raise WarpwaterError(
                        f"USD prim {prim.GetPath()} authors {name} but has no PhysicsMassAPI; add "
                        'prepend apiSchemas = ["PhysicsMassAPI"] to it')
                found[(who, name)] = value
    kg, m = units.kilograms_per_unit, units.meters_per_unit
    for key in (("body", "physics:mass"), ("collider", "physics:mass")):
        if key in found:
            return None, found[key] * kg
    for key in (("collider", "physics:density"), ("body", "physics:density")):
        if key in found:
            return found[key] * kg / m**3, None
    raise WarpwaterError(
        f"USD body {body_prim.GetPath()} has no mass: author physics:mass [kg] or physics:density [kg/m^3] > 0 "
        "with PhysicsMassAPI on the body or its collision shape (USD's fallback density of 1000 kg/m^3 would make "
        "it neutrally buoyant, so warpwater asks for an explicit value)")


def _colliders(body_prim):
    from pxr import Usd, UsdPhysics

    found, gprims = [], []
    it = iter(Usd.PrimRange(body_prim))
    for prim in it:
        if prim != body_prim and prim.HasAPI(UsdPhysics.RigidBodyAPI):
            raise WarpwaterError(f"USD body {body_prim.GetPath()} contains another rigid body {prim.GetPath()}; "
                                 "nested rigid bodies are not supported")
        if prim.HasAPI(UsdPhysics.CollisionAPI):
            found.append(prim)
        elif prim.GetTypeName() in ("Cube", "Sphere", "Capsule", "Mesh"):
            gprims.append(prim)
    if not found:
        hint = f" ({', '.join(str(p.GetPath()) for p in gprims)} lack it)" if gprims else ""
        raise WarpwaterError(
            f"USD body {body_prim.GetPath()} has no collision shape: apply PhysicsCollisionAPI to one Cube, Sphere, "
            f"Capsule or Mesh prim (the body itself or a child){hint}")
    if len(found) > 1:
        raise WarpwaterError(
            f"USD body {body_prim.GetPath()} has {len(found)} collision shapes ({', '.join(str(p.GetPath()) for p in found)}); "
            "warpwater bodies take exactly one (merge the meshes, or make several bodies)")
    return found[0]


def _op_numbers(value) -> np.ndarray | None:
    """An xformOp's value as float64 numbers (a quaternion as (w, x, y, z)); None if unset."""
    if value is None:
        return None
    if hasattr(value, "GetReal"):
        return np.array([value.GetReal(), *value.GetImaginary()], dtype=np.float64)
    return np.asarray(value, dtype=np.float64)


def _decompose(where: str, m: np.ndarray):
    """Gf row-vector matrix -> (translation, rotation R (columns = world images of the local
    axes), per-axis scale s, sheared?) with M[:3, :3] = diag(s) R^T."""
    if not np.all(np.isfinite(m)):
        raise WarpwaterError(f"{where}: its world transform (xformOp:* of the prim or its parents) is not finite "
                             f"(NaN or inf in {_fmt(np.asarray(m, dtype=np.float64))})")
    lin, trans = m[:3, :3], m[3, :3].copy()
    scale = np.linalg.norm(lin, axis=1)
    if scale.min() <= 1e-12 * max(1.0, scale.max()):
        raise WarpwaterError(f"{where}: its world transform has a zero scale ({scale.tolist()})")
    rows = lin / scale[:, None]
    if np.linalg.det(rows) < 0.0:
        raise WarpwaterError(f"{where}: its world transform mirrors (negative scale); use positive scales")
    sheared = np.abs(rows @ rows.T - np.eye(3)).max() > _SCALE_TOL
    return trans, rows.T, scale, sheared


def _triangles(where: str, counts, indices, left_handed: bool) -> np.ndarray:
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if counts.size == 0 or counts.min() < 3 or counts.sum() != indices.size:
        raise WarpwaterError(f"{where}: faceVertexCounts must all be >= 3 and sum to the number of "
                             f"faceVertexIndices ({indices.size}), got {counts.tolist()[:8]}...")
    ntri = counts - 2
    start = np.repeat(np.cumsum(counts) - counts, ntri)
    k = np.arange(ntri.sum()) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    tris = np.stack([indices[start], indices[start + 1 + k], indices[start + 2 + k]], axis=1)
    return tris[:, [0, 2, 1]] if left_handed else tris


def _shape_of(collider, where: str, units: StageUnits) -> dict:
    """BodySpec fields (shape, sizes, position, orientation) of one collision prim, from its
    world matrix in warpwater's world (M S)."""
    from pxr import Usd, UsdGeom

    t = Usd.TimeCode.EarliestTime()
    prim = collider
    while prim and prim.IsA(UsdGeom.Xformable):  # USD would quietly read a zero quaternion as identity
        for op in UsdGeom.Xformable(prim).GetOrderedXformOps():
            if op.GetOpType() == UsdGeom.XformOp.TypeOrient:
                q = op.Get(t)
                if q is not None and q.GetLength() < 1e-9:
                    raise WarpwaterError(f"{where}: {op.GetName()} of {prim.GetPath()} is a zero quaternion; "
                                         "orientations must have non-zero length (identity: (1, 0, 0, 0))")
            value = _op_numbers(op.Get(t))
            if value is not None and not np.all(np.isfinite(value)):
                raise WarpwaterError(f"{where}: {op.GetName()} of {prim.GetPath()} must be finite (no NaN or inf), "
                                     f"got {_fmt(value)}")
        prim = prim.GetParent()
    m = units.world(np.array(UsdGeom.Xformable(collider).ComputeLocalToWorldTransform(t), dtype=np.float64))
    trans, rot, scale, sheared = _decompose(where, m)
    kind = collider.GetTypeName()
    uniform = np.ptp(scale) <= _SCALE_TOL * scale.max()
    if kind != "Mesh" and sheared:
        raise WarpwaterError(f"{where}: a sheared transform is supported on Mesh colliders only")
    if kind in ("Sphere", "Capsule") and not uniform:
        raise WarpwaterError(f"{where}: non-uniform scale {scale.tolist()} is not supported on a {kind} (as in "
                             "UsdPhysics); change its radius/height instead")
    q = matrix_to_quat(rot)
    out = {"position": tuple(trans), "orientation": tuple(q)}
    if kind == "Cube":
        size = float(UsdGeom.Cube(collider).GetSizeAttr().Get(t))
        out.update(shape="box", half_extents=tuple(0.5 * size * scale))
    elif kind == "Sphere":
        out.update(shape="sphere", radius=float(UsdGeom.Sphere(collider).GetRadiusAttr().Get(t)) * scale[0])
    elif kind == "Capsule":
        cap = UsdGeom.Capsule(collider)
        axis = str(cap.GetAxisAttr().Get(t))
        out.update(shape="capsule", radius=float(cap.GetRadiusAttr().Get(t)) * scale[0],
                   half_height=0.5 * float(cap.GetHeightAttr().Get(t)) * scale[0],
                   orientation=tuple(quat_multiply(q, _CAPSULE_AXIS_QUAT[axis])))
    elif kind == "Mesh":
        mesh = UsdGeom.Mesh(collider)
        pts = mesh.GetPointsAttr().Get(t)
        counts, idx = mesh.GetFaceVertexCountsAttr().Get(t), mesh.GetFaceVertexIndicesAttr().Get(t)
        if pts is None or counts is None or idx is None:
            raise WarpwaterError(f"{where}: a Mesh collider needs points, faceVertexCounts and faceVertexIndices")
        pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        faces = _triangles(where, counts, idx, mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded)
        if sheared:  # keep the whole linear map in the vertices, identity orientation
            out.update(orientation=(0.0, 0.0, 0.0, 1.0))
            pts = pts @ m[:3, :3]
        else:
            pts = pts * scale
        out.update(shape="mesh", vertices=pts, faces=faces)
    else:
        raise WarpwaterError(f"{where} is a {kind or 'typeless prim'}; collision shapes must be Cube, Sphere, "
                             "Capsule or Mesh")
    return out


def _velocities(body_prim, units: StageUnits):
    """(linear [m/s], angular [rad/s]) in warpwater's world from physics:velocity [units/s] and
    angularVelocity [deg/s], both in the parent's frame."""
    from pxr import Usd, UsdGeom

    parent = body_prim.GetParent()
    lin = np.eye(3)
    if parent and parent.IsA(UsdGeom.Xformable):
        lin = np.array(UsdGeom.Xformable(parent).ComputeLocalToWorldTransform(Usd.TimeCode.EarliestTime()))[:3, :3]
    lin = lin @ units.linear
    rot = lin / np.linalg.norm(lin, axis=1)[:, None]
    where = f"USD body {body_prim.GetPath()}"
    v = _authored(body_prim, "physics:velocity")
    w = _authored(body_prim, "physics:angularVelocity")
    v = np.zeros(3) if v is None else check_finite(f"{where}: physics:velocity", list(v)) @ lin
    w = np.zeros(3) if w is None else np.radians(check_finite(f"{where}: physics:angularVelocity", list(w))) @ rot
    return tuple(v), tuple(w)


def _warpwater_attributes(prim, table: dict, where: str, units: StageUnits) -> dict:
    """The prim's ``warpwater:`` attributes (names in ``table``, else an error naming the closest
    accepted ones) in warpwater units."""
    prefix = f"{NAMESPACE}:"
    attrs = {}
    for attr in prim.GetAttributes():
        name = attr.GetName()
        if name.startswith(prefix) and attr.HasAuthoredValue():
            key = name[len(prefix):]
            if key not in table:
                raise WarpwaterError(f"{where}: {unknown_name_message([key], list(table))}")
            attrs[key] = python_attribute_value(attr)
    return convert_attributes(attrs, table, units)


def _body_spec(body_prim, units: StageUnits) -> BodySpec:
    from pxr import UsdGeom

    where = f"USD body {body_prim.GetPath()}"
    collider = _colliders(body_prim)
    shape = _shape_of(collider, f"collision shape {collider.GetPath()}", units)
    density, mass = _mass_of(body_prim, collider, units)
    lin, ang = _velocities(body_prim, units)
    attrs = _warpwater_attributes(body_prim, BODY_UNITS, where, units)
    color = (0.55, 0.38, 0.2)
    dc = UsdGeom.Gprim(collider).GetDisplayColorAttr().Get()
    if dc is not None and len(dc):
        color = tuple(float(min(max(c, 0.0), 1.0)) for c in dc[0])
    spec = BodySpec(density=density, mass=mass, linear_velocity=lin, angular_velocity=ang,
                    name=body_prim.GetName(), prim_path=str(body_prim.GetPath()),
                    collider_name=collider.GetName() if collider != body_prim else "Collision", color=color, **shape)
    for key, value in attrs.items():
        if key == "samples_per_axis" and isinstance(value, tuple):
            value = tuple(int(v) for v in value)
        setattr(spec, key, value)
    dry = read_dry_volume(body_prim, spec, units, _triangles)  # rel warpwater:dryVolume (hull masking)
    if dry is not None:
        spec.dry_volume, spec.dry_volume_prim = dry[:2], dry[2]
    try:
        spec.validate()
    except WarpwaterError as exc:
        raise WarpwaterError(f"{where}: {exc}") from None
    return spec


def read_bodies(stage_or_path, body_prims=None) -> list[BodySpec]:
    """The floating bodies of a stage (see the module docstring for the schema).

    Args:
        stage_or_path: a ``Usd.Stage`` or a USD file path.
        body_prims: read only these prim paths (each must carry ``PhysicsRigidBodyAPI``);
            default: every prim with an enabled ``PhysicsRigidBodyAPI``.

    Raises:
        WarpwaterError: a listed or ``warpwater:``-attributed prim without the UsdPhysics
        schema; no, several or unsupported collision shapes; missing, negative or non-finite
        mass/density; bad sizes, zero scale, non-watertight meshes; unknown ``warpwater:``
        attributes; stage metadata warpwater cannot honour (:func:`~warpwater.io.usd_stage.stage_units`).
    """
    from pxr import Sdf, UsdPhysics

    stage, path, units = _stage(stage_or_path)
    if body_prims is not None:
        prims = []
        for p in body_prims:
            if not isinstance(p, str) or not Sdf.Path.IsValidPathString(p):
                raise WarpwaterError(f"body prim paths must be USD prim paths such as '/World/Crate', got {p!r}")
            prim = stage.GetPrimAtPath(p)
            if not prim:
                raise WarpwaterError(f"missing USD prim {p} in {path!r}")
            if not prim.HasAPI(UsdPhysics.RigidBodyAPI):
                raise WarpwaterError(f"USD prim {p} in {path!r} has no PhysicsRigidBodyAPI; {_HOW_TO_MARK}")
            prims.append(prim)
    else:
        prims = []
        for prim in stage.Traverse():
            if prim.HasAPI(UsdPhysics.RigidBodyAPI):
                prims.append(prim)
            elif not prim.IsA(UsdPhysics.Scene) and not prim.HasAttribute(MODEL_ATTRIBUTE):
                marked = [a for a in BODY_ATTRIBUTES if prim.HasAttribute(f"{NAMESPACE}:{a}")]
                if marked:
                    raise WarpwaterError(
                        f"USD prim {prim.GetPath()} in {path!r} carries body attributes "
                        f"({', '.join(NAMESPACE + ':' + a for a in marked)}) but no PhysicsRigidBodyAPI; {_HOW_TO_MARK}")
    specs = []
    for prim in prims:
        rb = UsdPhysics.RigidBodyAPI(prim)
        if rb.GetRigidBodyEnabledAttr().Get() is False:
            continue
        if rb.GetKinematicEnabledAttr().Get():
            raise WarpwaterError(f"USD body {prim.GetPath()}: kinematic bodies (physics:kinematicEnabled) are not "
                                 "supported; warpwater only simulates free floating bodies")
        specs.append(_body_spec(prim, units))
    return specs


def read_body_solver(stage_or_path) -> BodySolverSettings | None:
    """Solver settings from the first ``PhysicsScene`` prim, or None when there is none.

    Gravity: ``physics:gravityDirection`` must point down the stage's up axis (unauthored or zero:
    USD's default, which does); ``physics:gravityMagnitude`` [units/s^2] scales to m/s^2
    (unauthored or -inf: Earth gravity, 9.81 m/s^2).
    """
    from pxr import UsdPhysics

    stage, _, units = _stage(stage_or_path)
    prim = next((p for p in stage.Traverse() if p.IsA(UsdPhysics.Scene)), None)
    if prim is None:
        return None
    where = f"USD physics scene {prim.GetPath()}"
    scene = UsdPhysics.Scene(prim)
    settings = BodySolverSettings()
    direction = scene.GetGravityDirectionAttr().Get()
    if direction is not None and np.linalg.norm(list(direction)) > 0.0:
        d = np.asarray(list(direction), dtype=np.float64) @ units.rotation
        d /= np.linalg.norm(d)
        if np.abs(d - np.array([0.0, -1.0, 0.0])).max() > 1e-6:
            down = "(0, -1, 0)" if units.up_axis == "Y" else "(0, 0, -1)"
            raise WarpwaterError(f"{where}: physics:gravityDirection must be {down} (down the stage's "
                                 f"upAxis {units.up_axis!r}), got {tuple(direction)}")
    magnitude = scene.GetGravityMagnitudeAttr().Get()
    if magnitude is not None and math.isfinite(magnitude):  # -inf: "earth gravity"
        if magnitude < 0.0:
            raise WarpwaterError(f"{where}: physics:gravityMagnitude must be >= 0 [units/s^2], got {magnitude}")
        settings.gravity = float(magnitude) * units.meters_per_unit
    else:
        settings.gravity = GRAVITY
    attrs = _warpwater_attributes(prim, SOLVER_UNITS, where, units)
    settings = replace(settings, **attrs)
    try:
        settings.validate()
    except WarpwaterError as exc:
        raise WarpwaterError(f"{where}: {exc}") from None
    return settings


# --------------------------------------------------------------------------------------------
# writing


def _define_parents(stage, path):
    from pxr import Sdf, UsdGeom

    if not Sdf.Path.IsValidPathString(path):
        raise WarpwaterError(f"body prim path must be a USD prim path such as '/World/Crate', got {path!r}")
    sdf = Sdf.Path(path)
    if not sdf.IsAbsolutePath() or not sdf.IsPrimPath() or not sdf.HasPrefix("/World") or sdf == Sdf.Path("/World"):
        raise WarpwaterError(f"body prim path must be an absolute prim path below /World, got {path!r}")
    if stage.GetPrimAtPath(sdf):
        raise WarpwaterError(f"body prim path {path!r} is already defined in this stage")
    for parent in sdf.GetParentPath().GetPrefixes():
        prim = stage.GetPrimAtPath(parent)
        if not prim:
            UsdGeom.Xform.Define(stage, parent)
        elif prim.IsA(UsdGeom.Gprim):
            raise WarpwaterError(f"body prim path {path!r} lies below the gprim {parent}; USD forbids nested gprims")
    return sdf


def body_prim_paths(specs) -> list[str]:
    """Each spec's prim path: ``spec.prim_path`` or ``/World/Bodies/<name>`` (``Body_<i>`` unnamed)."""
    from pxr import Tf

    paths, seen = [], set()
    for i, spec in enumerate(specs):
        path = spec.prim_path or f"{BODIES_ROOT}/{Tf.MakeValidIdentifier(spec.name or f'Body_{i}')}"
        if path in seen:
            raise WarpwaterError(f"two bodies share the prim path {path!r}; give them distinct names")
        seen.add(path)
        paths.append(path)
    return paths


def _author_collider(stage, path, spec: BodySpec):
    from pxr import Gf, UsdGeom, UsdPhysics, Vt

    if spec.shape == "box":
        geom = UsdGeom.Cube.Define(stage, path)
        geom.CreateSizeAttr().Set(2.0)
        geom.AddScaleOp().Set(Gf.Vec3f(*map(float, spec.half_extents)))
        geom.CreateExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(-1.0), Gf.Vec3f(1.0)]))
    elif spec.shape == "sphere":
        geom = UsdGeom.Sphere.Define(stage, path)
        r = float(spec.radius)
        geom.CreateRadiusAttr().Set(r)
        geom.CreateExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(-r), Gf.Vec3f(r)]))
    elif spec.shape == "capsule":
        geom = UsdGeom.Capsule.Define(stage, path)
        r, h = float(spec.radius), float(spec.half_height)
        geom.CreateRadiusAttr().Set(r)
        geom.CreateHeightAttr().Set(2.0 * h)
        geom.CreateAxisAttr().Set(UsdGeom.Tokens.y)
        geom.CreateExtentAttr().Set(Vt.Vec3fArray([Gf.Vec3f(-r, -h - r, -r), Gf.Vec3f(r, h + r, r)]))
    elif spec.shape == "mesh":
        geom = UsdGeom.Mesh.Define(stage, path)
        verts = np.asarray(spec.vertices, dtype=np.float32)
        faces = np.asarray(spec.faces, dtype=np.int32)
        geom.CreatePointsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(verts)))
        geom.CreateFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
        geom.CreateFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(faces.reshape(-1))))
        geom.CreateSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
        geom.CreateExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([verts.min(0), verts.max(0)])))
    else:
        raise WarpwaterError(f"cannot write a body of shape {spec.shape!r} to USD (box, sphere, capsule, mesh)")
    color = check_color(f"body {spec.name!r} color", spec.color, 1.0)
    geom.CreateDisplayColorAttr().Set([Gf.Vec3f(*map(float, color))])
    UsdPhysics.CollisionAPI.Apply(geom.GetPrim())
    return geom


def author_physics_scene(stage, settings: BodySolverSettings, path: str = PHYSICS_SCENE_PATH) -> None:
    """Define a ``PhysicsScene`` with gravity along -Y and the solver's ``warpwater:`` attributes."""
    from pxr import Gf, UsdPhysics

    from .usd_conventions import usd_attribute_value

    settings.validate()
    _define_parents(stage, path)
    scene = UsdPhysics.Scene.Define(stage, path)
    scene.CreateGravityDirectionAttr().Set(Gf.Vec3f(0.0, -1.0, 0.0))
    scene.CreateGravityMagnitudeAttr().Set(float(settings.gravity))
    for name, value in settings.to_attributes().items():
        type_name, v = usd_attribute_value(name, value)
        scene.GetPrim().CreateAttribute(f"{NAMESPACE}:{name}", type_name, custom=True).Set(v)


class BodyPrimWriter:
    """Author bodies as UsdPhysics prims on a stage and write their transforms per frame.

    Typical use (what ``warpwater.scene.simulate`` does)::

        writer = StageWriter(path, fps=24)
        bodies = BodyPrimWriter(writer.stage, specs, settings)
        for f in range(frames):
            bodies.write_frame(f, model.body_com_offset, state.body_q.numpy())
            ...
        writer.save()
    """

    def __init__(self, stage, specs, settings: BodySolverSettings | None = None):
        from pxr import Gf, UsdGeom, UsdPhysics

        from .usd_conventions import usd_attribute_value

        specs = list(specs)
        settings = settings or BodySolverSettings()
        self.paths = body_prim_paths(specs)
        if specs and not stage.GetPrimAtPath(PHYSICS_SCENE_PATH):
            author_physics_scene(stage, settings)
        UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
        self._translate, self._orient = [], []
        for spec, path in zip(specs, self.paths):
            spec.validate()
            sdf = _define_parents(stage, path)
            xf = UsdGeom.Xform.Define(stage, sdf)
            prim = xf.GetPrim()
            rb = UsdPhysics.RigidBodyAPI.Apply(prim)
            mass = UsdPhysics.MassAPI.Apply(prim)
            if spec.mass is not None:
                mass.CreateMassAttr().Set(float(spec.mass))
            else:
                mass.CreateDensityAttr().Set(float(spec.density))
            rb.CreateVelocityAttr().Set(Gf.Vec3f(*map(float, spec.linear_velocity)))
            rb.CreateAngularVelocityAttr().Set(Gf.Vec3f(*map(float, np.degrees(spec.angular_velocity))))
            q = np.asarray(spec.orientation, dtype=np.float64)
            q /= np.linalg.norm(q)
            t_op = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble)
            o_op = xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble)
            t_op.Set(Gf.Vec3d(*map(float, spec.position)))
            o_op.Set(Gf.Quatd(float(q[3]), float(q[0]), float(q[1]), float(q[2])))
            self._translate.append(t_op)
            self._orient.append(o_op)
            for key in BODY_ATTRIBUTES:
                value = getattr(spec, key)
                if value is not None:
                    if key == "samples_per_axis" and np.ndim(value) == 0:
                        value = int(value)
                    elif key == "samples_per_axis":
                        value = tuple(int(v) for v in value)
                    type_name, v = usd_attribute_value(key, value)
                    prim.CreateAttribute(f"{NAMESPACE}:{key}", type_name, custom=True).Set(v)
            _author_collider(stage, sdf.AppendChild(spec.collider_name), spec)
            author_dry_volume(stage, sdf, spec)

    def write_frame(self, time_code: float, com_offset: np.ndarray, body_q: np.ndarray) -> None:
        """Author the shape-frame pose of every body at ``time_code`` from ``BodyState.body_q``
        (N, 7) and ``BodyModel.body_com_offset`` (N, 3). Non-finite poses raise."""
        from pxr import Gf

        body_q = np.asarray(body_q, dtype=np.float64).reshape(-1, 7)
        if body_q.shape[0] != len(self.paths):
            raise WarpwaterError(f"body_q holds {body_q.shape[0]} poses for {len(self.paths)} bodies")
        if not np.all(np.isfinite(body_q)):
            bad = [self.paths[i] for i in np.nonzero(~np.all(np.isfinite(body_q), axis=1))[0]]
            raise WarpwaterError(f"non-finite body pose at time code {time_code:g} for {', '.join(bad)}; the "
                                 "simulation diverged (lower the time step or raise the substeps)")
        poses = shape_frame_poses(body_q, com_offset)
        t = float(time_code)
        for i, (t_op, o_op) in enumerate(zip(self._translate, self._orient)):
            p, q = poses[i, :3], poses[i, 3:]
            t_op.Set(Gf.Vec3d(*map(float, p)), t)
            o_op.Set(Gf.Quatd(float(q[3]), float(q[0]), float(q[1]), float(q[2])), t)


def read_body_frames(stage_or_path, prim_path: str):
    """(time_codes (T,), positions (T, 3), orientations (T, 4) x, y, z, w) of a written body prim
    (its ``xformOp:translate`` / ``xformOp:orient`` samples), in warpwater's world: on a stage that
    is not Y-up metres, the prim's world matrix at each sample time, M S, decomposed."""
    from pxr import Usd, UsdGeom

    stage, path, units = _stage(stage_or_path)
    prim = stage.GetPrimAtPath(prim_path)
    if not prim:
        raise WarpwaterError(f"missing USD prim {prim_path} in {path!r}")
    ops = {op.GetOpType(): op for op in UsdGeom.Xformable(prim).GetOrderedXformOps()}
    t_op, o_op = ops.get(UsdGeom.XformOp.TypeTranslate), ops.get(UsdGeom.XformOp.TypeOrient)
    if t_op is None or o_op is None:
        raise WarpwaterError(f"USD prim {prim_path} has no xformOp:translate and xformOp:orient")
    times = np.array(t_op.GetTimeSamples(), dtype=np.float64)
    pos = np.array([list(t_op.Get(t)) for t in times], dtype=np.float64).reshape(-1, 3)
    quats = [o_op.Get(t) for t in times]
    ori = np.array([[*q.GetImaginary(), q.GetReal()] for q in quats], dtype=np.float64).reshape(-1, 4)
    if not units.is_warpwater:
        xf = UsdGeom.Xformable(prim)
        for i, t in enumerate(times):
            m = units.world(np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(t)), dtype=np.float64))
            trans, rot, _, _ = _decompose(f"USD prim {prim_path} at time code {t:g}", m)
            pos[i], ori[i] = trans, matrix_to_quat(rot)
    return times, pos, ori


__all__ = ["BODY_ATTRIBUTES", "SOLVER_ATTRIBUTES", "BodyPrimWriter", "author_physics_scene", "body_prim_paths",
           "read_bodies", "read_body_frames", "read_body_solver", "shape_frame_poses"]
