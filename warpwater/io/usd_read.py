"""read_scene: the water prims, camera, sun and scenery meshes of a USD stage, as numpy data.

Dtypes: points, normals and uv are float32 (as USD stores them), face indices int32,
transforms float64 (4, 4) in Gf's row-vector convention: world = [p, 1] @ local_to_world.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..core import WarpwaterError
from .usd import (
    MODEL_ATTRIBUTE,
    NAMESPACE,
    STATIC_MODEL,
    CameraSpec,
    SunSpec,
    WaterMaterial,
    open_stage,
    python_attribute_value,
)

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
    """(V, 3) float32 points [m] at the default time (the rest surface), else the earliest sample."""
    face_indices: np.ndarray | None = None
    """(F, 3) int32 triangles (polygons fan-triangulated, counter-clockwise = rightHanded)."""
    normals: np.ndarray | None = None
    """(V, 3) float32 per-vertex normals at the same time as ``points`` (None if not vertex-interpolated)."""
    uv: np.ndarray | None = None
    """(V, 2) float32 ``primvars:st`` (None unless vertex-interpolated)."""
    local_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    """(4, 4) float64 row-major as Gf gives it: world = [p, 1] @ local_to_world."""
    material: WaterMaterial | None = None
    """The bound UsdPreviewSurface's inputs (unauthored ones take the UsdPreviewSurface
    defaults), or None when no UsdPreviewSurface is bound."""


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


@dataclass
class WaterFrames:
    """Time-sampled data of one water mesh (see :func:`read_water_frames`)."""

    path: str
    time_codes: np.ndarray
    """(T,) float64 time codes."""
    points: np.ndarray
    """(T, V, 3) float32."""
    normals: np.ndarray | None
    """(T, V, 3) float32, or None if the mesh has no normals."""
    primvars: dict[str, np.ndarray]
    """name -> (T, V) float32 for each time-sampled float[] vertex primvar (e.g. "foam")."""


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


def _mesh_geometry(prim):
    """(points, face_indices, normals, uv) of a UsdGeom.Mesh, numpy (see WaterPrimData)."""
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
    return points, faces, normals, uv


def _world_matrix(prim) -> np.ndarray:
    from pxr import Usd, UsdGeom

    return np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.EarliestTime()),
                    dtype=np.float64)


# UsdPreviewSurface input -> (WaterMaterial field, the input's fallback in the UsdPreviewSurface spec)
_PREVIEW_INPUTS = {"diffuseColor": ("color", (0.18, 0.18, 0.18)), "ior": ("ior", 1.5), "opacity": ("opacity", 1.0),
                   "roughness": ("roughness", 0.5), "metallic": ("metallic", 0.0)}


def _preview_surface_inputs(prim) -> dict | None:
    """Authored values of the bound UsdPreviewSurface's inputs {name: value}, None if none is bound."""
    from pxr import UsdShade

    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not material:
        return None
    shader = material.ComputeSurfaceSource()[0]
    if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        return None
    values = {}
    for name in _PREVIEW_INPUTS:
        inp = shader.GetInput(name)
        value = inp.Get() if inp else None  # a connected (textured) input has no value here
        if value is not None:
            values[name] = tuple(float(c) for c in value) if name == "diffuseColor" else float(value)
    return values


def _water_material(prim) -> WaterMaterial | None:
    values = _preview_surface_inputs(prim)
    if values is None:
        return None
    return WaterMaterial(**{field_name: values.get(name, fallback)
                            for name, (field_name, fallback) in _PREVIEW_INPUTS.items()})


def _bound_color(prim) -> tuple[float, float, float]:
    from pxr import UsdGeom

    values = _preview_surface_inputs(prim)
    if values and "diffuseColor" in values:
        return values["diffuseColor"]
    dc = UsdGeom.Gprim(prim).GetDisplayColorAttr().Get()
    if dc is not None and len(dc):
        return tuple(float(c) for c in dc[0])
    return (0.5, 0.5, 0.5)


# --------------------------------------------------------------------------------------------
# water, camera, sun


def _water_prim_data(prim) -> WaterPrimData:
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
    attributes = {}
    prefix = f"{NAMESPACE}:"
    for attr in prim.GetAttributes():
        name = attr.GetName()
        if name.startswith(prefix) and name != MODEL_ATTRIBUTE and attr.HasAuthoredValue():
            attributes[name[len(prefix):]] = python_attribute_value(attr)
    data = WaterPrimData(path=str(prim.GetPath()), model_name=str(model_name), attributes=attributes,
                         local_to_world=_world_matrix(prim), material=_water_material(prim))
    if prim.IsA(UsdGeom.Mesh):
        data.points, data.face_indices, data.normals, data.uv = _mesh_geometry(prim)
    return data


def _camera_spec(prim) -> CameraSpec:
    from pxr import Usd, UsdGeom

    cam = UsdGeom.Camera(prim)
    t = Usd.TimeCode.EarliestTime()
    m = _world_matrix(prim)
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
        clipping_range=(float(near), float(far)),
    )


def _sun_spec(prim) -> SunSpec:
    from pxr import Usd, UsdLux

    light = UsdLux.DistantLight(prim)
    t = Usd.TimeCode.EarliestTime()
    m = _world_matrix(prim)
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


def read_scene(path: str | os.PathLike, water_prim: str | None = None) -> SceneData:
    """Read a warpwater scene: water prims, first camera, first distant light, scenery meshes, timing.

    Args:
        path: a .usda/.usdc/.usd file.
        water_prim: read only this water prim (else every prim carrying ``warpwater:model``).

    Raises:
        WarpwaterError: missing/unreadable file; no water prim; ``water_prim`` not found or not a
        water prim; ``warpwater:model`` not a token; a ``warpwater:*`` attribute of unsupported type.
    """
    from pxr import UsdGeom, UsdLux

    path = os.fspath(path)
    stage = open_stage(path)
    water = [_water_prim_data(p) for p in _find_water_prims(stage, path, water_prim)]
    water_paths = [p.GetPath() for p in stage.Traverse() if p.HasAttribute(MODEL_ATTRIBUTE)]
    camera = sun = None
    meshes = []
    for prim in stage.Traverse():
        if camera is None and prim.IsA(UsdGeom.Camera):
            camera = _camera_spec(prim)
        elif sun is None and prim.IsA(UsdLux.DistantLight):
            sun = _sun_spec(prim)
        elif prim.IsA(UsdGeom.Mesh) and not any(prim.GetPath().HasPrefix(w) for w in water_paths):
            img = UsdGeom.Imageable(prim)
            if img.ComputeVisibility() == UsdGeom.Tokens.invisible or \
                    img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                continue
            points, faces, normals, uv = _mesh_geometry(prim)
            if points is None or faces is None:
                continue
            meshes.append(MeshData(path=str(prim.GetPath()), points=points, face_indices=faces, normals=normals,
                                   uv=uv, local_to_world=_world_matrix(prim), color=_bound_color(prim)))
    return SceneData(path=path, water=water, camera=camera, sun=sun, fps=float(stage.GetTimeCodesPerSecond()),
                     start_time_code=float(stage.GetStartTimeCode()), end_time_code=float(stage.GetEndTimeCode()),
                     meshes=meshes)


def read_water_frames(path: str | os.PathLike, water_prim: str | None = None,
                      time_codes=None) -> WaterFrames:
    """Load the time-sampled points, normals and float primvars of one water mesh.

    Args:
        path: USD file.
        water_prim: the water prim (default: the only / first one).
        time_codes: time codes to read at (default: the time samples of ``points``); between
            samples USD interpolates linearly.
    """
    from pxr import Usd, UsdGeom

    path = os.fspath(path)
    stage = open_stage(path)
    prim = _find_water_prims(stage, path, water_prim)[0]
    if not prim.IsA(UsdGeom.Mesh):
        raise WarpwaterError(f"USD prim {prim.GetPath()} is a {prim.GetTypeName()}, not a Mesh; it has no frames")
    mesh = UsdGeom.Mesh(prim)
    points_attr = mesh.GetPointsAttr()
    times = np.asarray(points_attr.GetTimeSamples() if time_codes is None else time_codes, dtype=np.float64)
    if times.ndim != 1 or times.size == 0:
        raise WarpwaterError(f"USD mesh {prim.GetPath()} in {path!r}: no time samples of points to read "
                             f"(time_codes={time_codes!r})")

    def stack(get, width, what):
        frames = [get(Usd.TimeCode(float(t))) for t in times]
        if any(f is None for f in frames):
            return None
        arrs = [np.asarray(f, dtype=np.float32) for f in frames]
        if len({a.shape for a in arrs}) != 1:
            raise WarpwaterError(f"USD mesh {prim.GetPath()}: {what} changes size between time samples "
                                 f"({sorted({a.shape[0] for a in arrs})}); varying topology is not supported")
        out = np.stack(arrs)
        return out.reshape(len(times), -1) if width == 1 else out.reshape(len(times), -1, width)

    points = stack(points_attr.Get, 3, "points")
    normals_attr = mesh.GetNormalsAttr()
    normals = stack(normals_attr.Get, 3, "normals") if normals_attr.HasAuthoredValue() else None
    primvars = {}
    for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvars():
        if str(pv.GetTypeName()) == "float[]" and pv.GetInterpolation() == UsdGeom.Tokens.vertex \
                and pv.GetAttr().GetNumTimeSamples():
            primvars[pv.GetPrimvarName()] = stack(pv.ComputeFlattened, 1, f"primvars:{pv.GetPrimvarName()}")
    return WaterFrames(path=str(prim.GetPath()), time_codes=times, points=points, normals=normals, primvars=primvars)


def build_water_model(data: WaterPrimData):
    """The wave model of a water prim: ``model_class(name).from_attributes(attributes)``.

    Returns None for ``model_name == "static"`` (the mesh is used as authored; then points and
    faces must be present). Unknown names raise the registry's error listing the known models.
    """
    from .. import waves  # noqa: F401  (importing the package registers the models)
    from ..waves.base import model_class

    if data.model_name == STATIC_MODEL:
        if data.points is None or data.face_indices is None:
            raise WarpwaterError(f"water prim {data.path} has {MODEL_ATTRIBUTE} = 'static' but no authored points "
                                 "and faces; a static water prim must be a Mesh with points, faceVertexCounts "
                                 "and faceVertexIndices")
        if data.attributes:
            raise WarpwaterError(f"water prim {data.path}: a 'static' water prim takes no warpwater: parameters, "
                                 f"got {sorted(data.attributes)}")
        return None
    return model_class(data.model_name).from_attributes(data.attributes)
