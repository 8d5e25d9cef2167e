"""read_scene: the water prims, camera, sun and scenery meshes of a USD stage, as numpy data.

Dtypes: points, normals and uv are float32 (as USD stores them), face indices int32,
transforms float64 (4, 4) in Gf's row-vector convention: world = [p, 1] @ local_to_world.

Everything comes back in warpwater's units and axes (Y up, metres, seconds), whatever the
stage's ``upAxis`` and ``metersPerUnit`` (:class:`~warpwater.io.usd_stage.StageUnits`): world
matrices are M S; mesh points are re-expressed as p A in the frame A^-1 M S (A = S's 3x3, so
a Z-up stage's local +Z is the points' +Y); ``warpwater:`` lengths and speeds are scaled
(:mod:`~warpwater.io.usd_units`); time codes stay time codes, seconds = time code /
``timeCodesPerSecond``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..core import WarpwaterError, check_finite
from .usd_conventions import (
    MODEL_ATTRIBUTE,
    NAMESPACE,
    STATIC_MODEL,
    SURFACE_ATTRIBUTES,
    CameraSpec,
    SunSpec,
    WaterMaterial,
    python_attribute_value,
)
from .usd_shading import (  # noqa: F401  (TextureSpec, DomeSpec: public through this module too)
    DomeSpec,
    TextureSpec,
    bound_color,
    bound_preview_surface,
    dome_spec,
    rgb_of,
    uv_texture,
    water_material,
)
from .usd_stage import StageUnits, open_stage, stage_units
from .usd_units import DYNAMIC_INPUT_UNITS, FOAM_UNITS, attribute_hint, convert_water_attributes, has_dynamic_layer, likely_typos
from .water_optics import OPTICS_ATTRIBUTES, WaterOptics, optics_from_prim

CAMERA_TARGET_DISTANCE = 10.0
"""A camera read back gets target = position + CAMERA_TARGET_DISTANCE [m] * forward
(USD stores a view direction, not a target)."""

_HOW_TO_MARK = (
    "mark the water with a token attribute on a Mesh or Xform prim, e.g. in .usda: "
    "'custom token warpwater:model = \"static\"' (a mesh used as authored) or a wave model name "
    "such as \"flat\", plus its parameters as warpwater:<name> attributes (see docs/usd-schema.md)"
)


@dataclass
class WaterPrimData:
    """One water prim (a Mesh or Xform carrying ``warpwater:model``)."""

    path: str
    """Prim path, e.g. "/World/Water"."""
    model_name: str
    """Value of ``warpwater:model``: a registered wave model name or "static"."""
    attributes: dict
    """``warpwater:*`` attributes except ``model``, names without the ``warpwater:`` prefix."""
    points: np.ndarray | None = None
    """(V, 3) float32 points [m] at the default time (the rest surface), else the earliest sample,
    in the prim's frame turned into warpwater's axes (see the module docstring)."""
    face_indices: np.ndarray | None = None
    """(F, 3) int32 triangles (polygons fan-triangulated, counter-clockwise = rightHanded)."""
    normals: np.ndarray | None = None
    """(V, 3) float32 per-vertex normals at the same time as ``points`` (None if not vertex-interpolated)."""
    uv: np.ndarray | None = None
    """(V, 2) float32 ``primvars:st`` (None unless vertex-interpolated)."""
    local_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    """(4, 4) float64 row-major as Gf gives it: world = [p, 1] @ local_to_world (warpwater's
    world: Y up, metres). A generated grid lies on this frame's y = 0 plane, i.e. normal to the
    prim's local axis named by the stage's ``upAxis``."""
    material: WaterMaterial | None = None
    """The bound UsdPreviewSurface's inputs (unauthored ones take the UsdPreviewSurface
    defaults), or None when no UsdPreviewSurface is bound."""
    optics: WaterOptics | None = None
    """The authored ``warpwater:optics`` / ``ior`` / ``absorption`` / ``scattering`` / ``phase_g``
    (coefficients in 1/m), or None if none is authored (:mod:`~warpwater.io.water_optics`); they are
    not in ``attributes``."""
    obstacle_meshes: list = field(default_factory=list)
    """``(mesh path, (V, 3) points in this prim's frame (``local_to_world``'s), (F, 3) triangles)`` of every
    UsdGeom.Mesh at or below the targets of the ``warpwater:obstacles`` relationship."""


@dataclass
class MeshData:
    """A non-water ``UsdGeom.Mesh`` (scenery), in its local frame."""

    path: str
    points: np.ndarray
    """(V, 3) float32 points [m] (default time, else the earliest sample)."""
    face_indices: np.ndarray
    """(F, 3) int32 triangles."""
    normals: np.ndarray | None
    """(V, 3) float32 vertex normals, or None."""
    uv: np.ndarray | None
    """(V, 2) float32 ``primvars:st``, or None."""
    local_to_world: np.ndarray
    """(4, 4) float64, world = [p, 1] @ local_to_world."""
    color: tuple[float, float, float]
    """Bound UsdPreviewSurface diffuseColor, else displayColor, else (0.5, 0.5, 0.5)."""
    emissive_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Bound UsdPreviewSurface emissiveColor (its fallback is black)."""
    diffuse_texture: "TextureSpec | None" = None
    """The UsdUVTexture connected to diffuseColor, if any (then ``color`` is only a fallback)."""
    emissive_texture: "TextureSpec | None" = None
    """The UsdUVTexture connected to emissiveColor, if any."""
    face_uv: np.ndarray | None = None
    """(F, 3, 2) float32 texture coordinates of each triangle corner, from the primvar the
    textures read (``primvars:st`` unless a UsdPrimvarReader_float2 names another); any
    interpolation (constant, uniform, vertex, varying, faceVarying; indexed or not). None if
    the mesh has no such primvar."""
    point_time_codes: np.ndarray | None = None
    """(T,) float64 time codes of ``points``' time samples when there are two or more, else None."""
    point_samples: np.ndarray | None = None
    """(T, V, 3) float32 points at those time codes (USD interpolates linearly between them and
    holds the first / last value outside), else None."""


@dataclass
class SceneData:
    """What :func:`read_scene` returns."""

    path: str
    water: list[WaterPrimData]
    camera: CameraSpec | None
    """The first ``UsdGeom.Camera`` in traversal order (target = position + 10 m * forward)."""
    sun: SunSpec | None
    """The first ``UsdLux.DistantLight`` (direction = its world -Z axis)."""
    fps: float
    """``timeCodesPerSecond``: seconds = time_code / fps."""
    start_time_code: float
    end_time_code: float
    meshes: list[MeshData] = field(default_factory=list)
    """Visible, non-guide Mesh prims that are neither water prims nor below one."""
    dome: DomeSpec | None = None
    """The first ``UsdLux.DomeLight`` (or DomeLight_1), or None."""
    units: StageUnits | None = None
    """The stage's axes and units, which the reader converted from."""


# --------------------------------------------------------------------------------------------
# mesh helpers


def triangulate(counts: np.ndarray, indices: np.ndarray, where: str, left_handed: bool = False) -> np.ndarray:
    """Fan-triangulate polygons: face (v0, v1, ..., v_{n-1}) -> (v0, v_k, v_{k+1}), k = 1..n-2.

    Args:
        counts: (F,) faceVertexCounts, each >= 3; indices: faceVertexIndices (sum(counts),).
        left_handed: flip each triangle so the result is counter-clockwise (rightHanded).

    Returns:
        (sum(counts - 2), 3) int32.
    """
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if counts.size and counts.min() < 3:
        raise WarpwaterError(f"{where}: faceVertexCounts must all be >= 3, got a face with {counts.min()} vertices")
    if counts.sum() != indices.size:
        raise WarpwaterError(f"{where}: faceVertexCounts sum to {counts.sum()} but there are "
                             f"{indices.size} faceVertexIndices")
    ntri = counts - 2
    face_start = np.repeat(np.cumsum(counts) - counts, ntri)
    k = np.arange(ntri.sum()) - np.repeat(np.cumsum(ntri) - ntri, ntri)
    tris = np.stack([indices[face_start], indices[face_start + 1 + k], indices[face_start + 2 + k]], axis=1)
    if left_handed:
        tris = tris[:, [0, 2, 1]]
    return tris.astype(np.int32)


def _value_default_or_earliest(attr):
    """(value, time) at the default time, else at the earliest time sample; (None, None) if unauthored."""
    from pxr import Usd

    if not attr or not attr.HasAuthoredValue():
        return None, None
    value = attr.Get(Usd.TimeCode.Default())
    if value is not None:
        return value, Usd.TimeCode.Default()
    samples = attr.GetTimeSamples()
    if samples:
        t = Usd.TimeCode(samples[0])
        return attr.Get(t), t
    return None, None


def _vertex_array(values, interpolation: str, count: int, width: int):
    """A per-vertex (count, width) float32 array, or None for other interpolations/sizes."""
    if values is None or interpolation not in ("vertex", "varying"):
        return None
    arr = np.asarray(values, dtype=np.float32)
    if arr.shape != (count, width):
        return None
    return arr


def _mesh_geometry(prim, units: StageUnits):
    """(points, face_indices, normals, uv) of a UsdGeom.Mesh, numpy (see WaterPrimData); points
    and normals in warpwater's axes and metres (:meth:`StageUnits.points`)."""
    from pxr import Usd, UsdGeom

    mesh = UsdGeom.Mesh(prim)
    where = f"USD mesh {prim.GetPath()}"
    pts, t = _value_default_or_earliest(mesh.GetPointsAttr())
    points = None if pts is None else np.asarray(pts, dtype=np.float32).reshape(-1, 3)
    t = Usd.TimeCode.Default() if t is None else t
    counts = mesh.GetFaceVertexCountsAttr().Get(t)
    indices = mesh.GetFaceVertexIndicesAttr().Get(t)
    faces = None
    if counts is not None and indices is not None and len(counts):
        left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
        faces = triangulate(np.asarray(counts), np.asarray(indices), where, left_handed=left)
        if points is not None and (faces.max() >= len(points) or faces.min() < 0):
            raise WarpwaterError(f"{where}: faceVertexIndices span [{faces.min()}, {faces.max()}] "
                                 f"but the mesh has {len(points)} points")
    normals = uv = None
    if points is not None:
        pv_api = UsdGeom.PrimvarsAPI(prim)
        pv_normals = pv_api.GetPrimvar("normals")  # primvars:normals wins over normals (USD rule)
        if pv_normals and pv_normals.HasAuthoredValue():
            normals = _vertex_array(pv_normals.ComputeFlattened(t), pv_normals.GetInterpolation(), len(points), 3)
        else:
            normals = _vertex_array(mesh.GetNormalsAttr().Get(t), mesh.GetNormalsInterpolation(), len(points), 3)
        st = pv_api.GetPrimvar("st")
        if st and st.HasAuthoredValue():
            uv = _vertex_array(st.ComputeFlattened(t), st.GetInterpolation(), len(points), 2)
    return units.points(points), faces, units.vectors(normals), uv


def _world_matrix(prim) -> np.ndarray:
    """The prim's stage world matrix at the earliest time (stage axes and units)."""
    from pxr import Usd, UsdGeom

    return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.EarliestTime()),
                    dtype=np.float64)


def _frame_matrix(prim, units: StageUnits) -> np.ndarray:
    """World matrix of the prim's frame turned into warpwater's axes and metres: A^-1 M S."""
    return units.frame(_world_matrix(prim))


def _corner_primvar(prim, name: str, width: int, time) -> np.ndarray | None:
    """A primvar as (F, 3, width) float32 per triangle corner (triangulated as _mesh_geometry)."""
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not pv or not pv.HasAuthoredValue():
        return None
    values = pv.ComputeFlattened(time)
    if values is None:
        return None
    values = np.asarray(values, dtype=np.float32).reshape(-1, width)
    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get(time), dtype=np.int64)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(time), dtype=np.int64)
    left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
    where = f"USD mesh {prim.GetPath()} primvars:{name}"
    corners = triangulate(counts, np.arange(indices.size), where, left_handed=left)  # face-vertex ids
    interp = pv.GetInterpolation()
    if interp == UsdGeom.Tokens.faceVarying:
        ids = corners
    elif interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        ids = indices[corners]
    elif interp == UsdGeom.Tokens.uniform:
        ids = np.repeat(np.repeat(np.arange(counts.size), counts - 2), 3).reshape(-1, 3)
    else:  # constant
        ids = np.zeros_like(corners)
    if ids.size and ids.max() >= values.shape[0]:
        raise WarpwaterError(f"{where}: {interp} interpolation needs more than the {values.shape[0]} "
                             "values authored")
    return values[ids]


def _point_samples(prim, units: StageUnits):
    """(time codes, (T, V, 3) points) of a mesh whose points have >= 2 time samples, else (None, None)."""
    from pxr import Usd, UsdGeom

    attr = UsdGeom.Mesh(prim).GetPointsAttr()
    times = attr.GetTimeSamples()
    if len(times) < 2:
        return None, None
    frames = [np.asarray(attr.Get(Usd.TimeCode(t)), dtype=np.float32).reshape(-1, 3) for t in times]
    if len({f.shape for f in frames}) != 1:
        raise WarpwaterError(f"USD mesh {prim.GetPath()}: points change size between time samples "
                             f"({sorted({f.shape[0] for f in frames})}); varying topology is not supported")
    return np.asarray(times, dtype=np.float64), units.points(np.stack(frames))


def _scenery_mesh(prim, units: StageUnits) -> "MeshData | None":
    from pxr import Usd

    points, faces, normals, uv = _mesh_geometry(prim, units)
    if points is None or faces is None:
        return None
    where = f"USD mesh {prim.GetPath()}"
    data = MeshData(path=str(prim.GetPath()), points=points, face_indices=faces, normals=normals,
                    uv=uv, local_to_world=_frame_matrix(prim, units), color=bound_color(prim))
    shader = bound_preview_surface(prim)
    if shader is not None:
        em = shader.GetInput("emissiveColor")
        data.emissive_color = rgb_of(em.Get() if em else None, (0.0, 0.0, 0.0))
        data.diffuse_texture = uv_texture(shader.GetInput("diffuseColor"), where)
        data.emissive_texture = uv_texture(shader.GetInput("emissiveColor"), where)
    varname = "st"
    for tex in (data.diffuse_texture, data.emissive_texture):
        if tex is not None:
            varname = tex.varname
    data.face_uv = _corner_primvar(prim, varname, 2, Usd.TimeCode.EarliestTime())
    data.point_time_codes, data.point_samples = _point_samples(prim, units)
    return data




def _water_attributes(prim, model_name: str, units: StageUnits) -> dict:
    """The prim's ``warpwater:*`` attributes except ``model`` and the optics (names without the
    namespace), in warpwater units (:func:`~warpwater.io.usd_units.convert_water_attributes`); file
    attributes resolved relative to their layer."""
    attributes = {}
    prefix = f"{NAMESPACE}:"
    skip = {MODEL_ATTRIBUTE} | {f"{prefix}{k}" for k in OPTICS_ATTRIBUTES}
    for attr in prim.GetAttributes():
        name = attr.GetName()
        if name.startswith(prefix) and name not in skip and attr.HasAuthoredValue():
            attributes[name[len(prefix):]] = python_attribute_value(attr)
    return convert_water_attributes(model_name, attributes, units, f"USD prim {prim.GetPath()} in {units.path!r}")


def _water_prim_data(prim, units: StageUnits) -> WaterPrimData:
    from pxr import Sdf, UsdGeom

    where = f"USD prim {prim.GetPath()}"
    model_attr = prim.GetAttribute(MODEL_ATTRIBUTE)
    if model_attr.GetTypeName() != Sdf.ValueTypeNames.Token:
        raise WarpwaterError(f"{where}: {MODEL_ATTRIBUTE} must be a token, got type {model_attr.GetTypeName()}; "
                             f"author it as 'custom token {MODEL_ATTRIBUTE} = \"<model name>\"'")
    model_name = model_attr.Get()
    if not model_name:
        raise WarpwaterError(f"{where}: {MODEL_ATTRIBUTE} has no value; it must name a wave model or 'static'")
    if not (prim.IsA(UsdGeom.Mesh) or prim.IsA(UsdGeom.Xform)):
        raise WarpwaterError(f"{where} carries {MODEL_ATTRIBUTE} but is a {prim.GetTypeName() or 'typeless prim'}; "
                             "water prims must be a Mesh or an Xform")
    attributes = _water_attributes(prim, str(model_name), units)
    data = WaterPrimData(path=str(prim.GetPath()), model_name=str(model_name), attributes=attributes,
                         local_to_world=_frame_matrix(prim, units), material=water_material(prim),
                         optics=optics_from_prim(prim, units.meters_per_unit))
    if prim.IsA(UsdGeom.Mesh):
        data.points, data.face_indices, data.normals, data.uv = _mesh_geometry(prim, units)
        _check_rest_surface(prim, data, where)
    data.obstacle_meshes = _obstacle_meshes(prim, data.local_to_world, units)
    return data


def _check_rest_surface(prim, data: WaterPrimData, where: str) -> None:
    """A wave model displaces a mesh's rest surface: the untimed default of ``points``. An
    animated mesh (two or more time samples) without one would be displaced a second time
    (its earliest frame already holds the waves), so it is refused; a single time sample
    (as some exporters write a still mesh) is taken as the rest surface."""
    from pxr import Usd, UsdGeom

    if data.model_name == STATIC_MODEL or "size" in data.attributes or "resolution" in data.attributes:
        return  # used as authored, or a generated grid: the points are not displaced
    attr = UsdGeom.Mesh(prim).GetPointsAttr()
    if attr.GetNumTimeSamples() >= 2 and attr.Get(Usd.TimeCode.Default()) is None:
        raise WarpwaterError(
            f"{where}: points are time-sampled ({attr.GetNumTimeSamples()} samples) with no untimed default, "
            f"so the rest surface that warpwater:model = {data.model_name!r} displaces is unknown (the earliest "
            "frame already holds waves); author the rest surface as the default value of points (warpwater "
            "simulate writes it), or set warpwater:model = \"static\" to use the animation as it is")


def _obstacle_meshes(prim, local_to_world: np.ndarray, units: StageUnits) -> list:
    """Meshes named by ``warpwater:obstacles`` (targets or their descendants), in the water
    prim's frame: local = [world, 1] @ inverse(local_to_world)."""
    from pxr import Usd, UsdGeom

    rel = prim.GetRelationship(f"{NAMESPACE}:obstacles")
    if not rel:
        return []
    where = f"USD prim {prim.GetPath()}: {NAMESPACE}:obstacles"
    to_local = np.linalg.inv(local_to_world)
    out = []
    for target in rel.GetTargets():
        tp = prim.GetStage().GetPrimAtPath(target)
        if not tp.IsValid():
            raise WarpwaterError(f"{where} targets {target}, which is not a prim on the stage")
        meshes = [p for p in Usd.PrimRange(tp) if p.IsA(UsdGeom.Mesh)]
        if not meshes:
            raise WarpwaterError(f"{where} targets {target}, which holds no UsdGeom.Mesh")
        for mp in meshes:
            pts, faces, _, _ = _mesh_geometry(mp, units)
            if pts is None or faces is None:
                raise WarpwaterError(f"{where}: mesh {mp.GetPath()} has no points or faces")
            world = np.c_[pts.astype(np.float64), np.ones(len(pts))] @ _frame_matrix(mp, units)
            out.append((str(mp.GetPath()), (world @ to_local)[:, :3], faces))
    return out


def _camera_spec(prim, units: StageUnits) -> CameraSpec:
    """The camera's world matrix M S (it looks down its local -Z, +Y up, in any stage); the
    clipping range scales by metersPerUnit; focal length and apertures pass unchanged (only
    their ratio, the field of view, matters)."""
    from pxr import Usd, UsdGeom

    cam = UsdGeom.Camera(prim)
    t = Usd.TimeCode.EarliestTime()
    m = units.world(_world_matrix(prim))
    position = m[3, :3]
    forward = -m[2, :3] / np.linalg.norm(m[2, :3])
    up = m[1, :3] / np.linalg.norm(m[1, :3])
    near, far = cam.GetClippingRangeAttr().Get(t)
    return CameraSpec(
        position=tuple(float(v) for v in position),
        target=tuple(float(v) for v in position + CAMERA_TARGET_DISTANCE * forward),
        up=tuple(float(v) for v in up),
        focal_length=float(cam.GetFocalLengthAttr().Get(t)),
        horizontal_aperture=float(cam.GetHorizontalApertureAttr().Get(t)),
        vertical_aperture=float(cam.GetVerticalApertureAttr().Get(t)),
        clipping_range=(float(near) * units.meters_per_unit, float(far) * units.meters_per_unit),
    )


def _sun_spec(prim, units: StageUnits) -> SunSpec:
    """The light travels along its world -Z axis (M S); intensity, angle and colour unchanged."""
    from pxr import Usd, UsdLux

    light = UsdLux.DistantLight(prim)
    t = Usd.TimeCode.EarliestTime()
    m = units.world(_world_matrix(prim))
    direction = -m[2, :3] / np.linalg.norm(m[2, :3])
    return SunSpec(
        direction=tuple(float(v) for v in direction),
        intensity=float(light.GetIntensityAttr().Get(t)),
        angle=float(light.GetAngleAttr().Get(t)),
        color=tuple(float(c) for c in light.GetColorAttr().Get(t)),
    )


def _find_water_prims(stage, path: str, water_prim: str | None):
    from pxr import Sdf

    if water_prim is not None:
        if not isinstance(water_prim, str) or not Sdf.Path.IsValidPathString(water_prim):
            raise WarpwaterError(f"water_prim must be a USD prim path such as '/World/Water', got {water_prim!r}")
        prim = stage.GetPrimAtPath(water_prim)
        if not prim:
            raise WarpwaterError(f"missing USD prim {water_prim} in {path!r}")
        if not prim.HasAttribute(MODEL_ATTRIBUTE):
            raise WarpwaterError(f"USD prim {water_prim} in {path!r} has no {MODEL_ATTRIBUTE} attribute; "
                                 f"{_HOW_TO_MARK}")
        return [prim]
    prims = [p for p in stage.Traverse() if p.HasAttribute(MODEL_ATTRIBUTE)]
    if not prims:
        raise WarpwaterError(f"{path!r} has no water prim (no prim carries {MODEL_ATTRIBUTE}); {_HOW_TO_MARK}")
    return prims


def read_scene(path: str | os.PathLike, water_prim: str | None = None, stage=None) -> SceneData:
    """Read a warpwater scene: water prims, first camera, first distant light, first dome light,
    scenery meshes (with their UsdPreviewSurface colours, textures and time-sampled points), timing,
    all in warpwater's axes and units (module docstring).

    Args:
        path: a .usda/.usdc/.usd file.
        water_prim: read only this water prim (else every prim carrying ``warpwater:model``).
        stage: the stage of ``path`` already opened (:func:`~warpwater.io.usd_stage.open_stage`),
            so that a caller reading more of it parses the file once.

    Raises:
        WarpwaterError: missing/unreadable file or layer (:func:`~warpwater.io.usd_stage.open_stage`);
        stage metadata warpwater cannot honour (:func:`~warpwater.io.usd_stage.stage_units`); no
        water prim; ``water_prim`` not found or not a water prim; ``warpwater:model`` not a token;
        a ``warpwater:*`` attribute of unsupported type, or of unknown unit on a non-metre stage;
        a name close to an accepted one that the model refuses (named with the closest
        accepted names, as :func:`build_water_model`).
    """
    from pxr import UsdGeom, UsdLux

    path = os.fspath(path)
    if stage is None:
        stage = open_stage(path)
    units = stage_units(stage, path)
    water = [_water_prim_data(p, units) for p in _find_water_prims(stage, path, water_prim)]
    for w in water:
        if w.model_name != STATIC_MODEL and likely_typos(w.model_name, w.attributes):
            build_water_model(w)  # a name close to an accepted one: a typo unless the model takes it
    water_paths = [p.GetPath() for p in stage.Traverse() if p.HasAttribute(MODEL_ATTRIBUTE)]
    camera = sun = dome = None
    meshes = []
    for prim in stage.Traverse():
        if camera is None and prim.IsA(UsdGeom.Camera):
            camera = _camera_spec(prim, units)
        elif sun is None and prim.IsA(UsdLux.DistantLight):
            sun = _sun_spec(prim, units)
        elif dome is None and (prim.IsA(UsdLux.DomeLight) or prim.IsA(UsdLux.DomeLight_1)):
            dome = dome_spec(prim, units, _world_matrix(prim))
        elif prim.IsA(UsdGeom.Mesh) and not any(prim.GetPath().HasPrefix(w) for w in water_paths):
            img = UsdGeom.Imageable(prim)
            if img.ComputeVisibility() == UsdGeom.Tokens.invisible or \
                    img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                continue
            mesh = _scenery_mesh(prim, units)
            if mesh is not None:
                meshes.append(mesh)
    return SceneData(path=path, water=water, camera=camera, sun=sun, fps=units.time_codes_per_second,
                     start_time_code=float(stage.GetStartTimeCode()), end_time_code=float(stage.GetEndTimeCode()),
                     meshes=meshes, dome=dome, units=units)


def with_obstacle_waterlines(attrs: dict, data: WaterPrimData, where: str) -> dict:
    """Add the waterlines of the ``warpwater:obstacles`` meshes (cut at y = ``warpwater:level``,
    default 0, in the water prim's frame) to a flow model's polygon obstacles."""
    from ..flow.obstacles import waterline_polygons

    if data.model_name != "flow":
        raise WarpwaterError(f"{where}: warpwater:obstacles shapes a generated current; it needs "
                             f"warpwater:model = 'flow', not {data.model_name!r}")
    level = float(check_finite(f"{where}: warpwater:level", attrs.get("level", 0.0)))
    polys = []
    for path, points, faces in data.obstacle_meshes:
        loops = waterline_polygons(points, faces, level, name=f"{where}: obstacle mesh {path}")
        if not loops:
            raise WarpwaterError(f"{where}: obstacle mesh {path} does not reach through the water surface "
                                 f"(y = {level:g} in the water prim's frame)")
        polys.extend(loops)
    pts = np.asarray(attrs.get("obstacle_polygon_points", np.zeros((0, 2))), dtype=np.float64).reshape(-1, 2)
    counts = [int(c) for c in attrs.get("obstacle_polygon_counts", [])]
    return dict(attrs, obstacle_polygon_points=np.concatenate([pts, *polys]),
                obstacle_polygon_counts=np.array(counts + [len(p) for p in polys], dtype=np.int32))


def model_from_attributes(model_name: str, attrs: dict, where: str):
    """``model_class(model_name).from_attributes(attrs)``; when the model refuses them and some
    names are unknown to it, the error names those, with the closest accepted names
    (:func:`~warpwater.io.usd_units.attribute_hint`)."""
    from ..waves.base import model_class

    cls = model_class(model_name)
    if has_dynamic_layer(model_name, attrs):  # impulses and follow feed the layer (io/usd_sources.py)
        attrs = {k: v for k, v in attrs.items() if k not in DYNAMIC_INPUT_UNITS}
    attrs = {k: v for k, v in attrs.items() if k not in FOAM_UNITS}  # the foam field's and spray's (scene_foam)
    try:
        return cls.from_attributes(attrs)
    except WarpwaterError as exc:
        hint = attribute_hint(model_name, attrs, str(exc))
        msg = f"{exc}; {hint}" if hint else str(exc)
        raise WarpwaterError(f"{where}: {msg}") from None


def build_water_model(data: WaterPrimData):
    """The wave model of a water prim (what :func:`warpwater.load_scene` simulates).

    The grid attributes (``warpwater:size``, ``resolution``, ``center``) shape the surface and are
    not passed to the model; the meshes of ``warpwater:obstacles`` become a flow model's polygon
    obstacles. Returns None for ``model_name == "static"`` (the mesh is used as authored; then
    points and faces must be present). Unknown model names raise the registry's error listing
    the known models; misspelt attributes are named with the closest accepted names.
    """
    where = f"water prim {data.path}"
    attrs = {k: v for k, v in data.attributes.items() if k not in SURFACE_ATTRIBUTES}
    if data.model_name == STATIC_MODEL:
        if data.points is None or data.face_indices is None:
            raise WarpwaterError(f"{where} has {MODEL_ATTRIBUTE} = 'static' but no authored points "
                                 "and faces; a static water prim must be a Mesh with points, faceVertexCounts "
                                 "and faceVertexIndices")
        if attrs:
            raise WarpwaterError(f"{where}: a 'static' water prim takes no warpwater: parameters, "
                                 f"got {sorted(attrs)}")
        return None
    if data.obstacle_meshes:
        attrs = with_obstacle_waterlines(attrs, data, where)
    return model_from_attributes(data.model_name, attrs, where)
