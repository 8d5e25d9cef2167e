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
    obstacle_meshes: list = field(default_factory=list)
    """``(mesh path, (V, 3) points in this prim's local frame, (F, 3) triangles)`` of every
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
class TextureSpec:
    """A ``UsdUVTexture`` shader feeding a UsdPreviewSurface colour input."""

    file: str
    """The resolved file path, or (when it does not resolve) the authored path anchored to the
    stage's folder; the file may be missing: renderers report that."""
    shader: str
    """Prim path of the UsdUVTexture shader."""
    authored: str = ""
    """``inputs:file`` as authored."""
    wrap_s: str = "useMetadata"
    wrap_t: str = "useMetadata"
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """rgb of ``inputs:scale`` (fallback (1, 1, 1, 1))."""
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """rgb of ``inputs:bias`` (fallback (0, 0, 0, 0))."""
    color_space: str = "auto"
    """``inputs:sourceColorSpace``: "auto", "sRGB" or "raw"."""
    channel: str = "rgb"
    """The texture output connected: "rgb", or one of "r", "g", "b", "a" (broadcast to RGB)."""
    varname: str = "st"
    """The texture-coordinate primvar (UsdPrimvarReader_float2 ``inputs:varname``)."""


@dataclass
class DomeSpec:
    """A ``UsdLux.DomeLight`` (environment light)."""

    path: str
    texture_file: str | None
    """Resolved ``inputs:texture:file`` (anchored to the stage's folder if it does not resolve),
    or None when no texture is authored (a uniform dome of ``color``)."""
    texture_format: str = "automatic"
    """``inputs:texture:format``; "automatic" and "latlong" read as OpenEXR lat-long maps."""
    intensity: float = 1.0
    exposure: float = 0.0
    """Radiance = color * intensity * 2^exposure * texel."""
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    local_to_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    """(4, 4) float64, world = [d, 0] @ local_to_world for a dome direction d."""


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


def _bound_preview_surface(prim):
    """The bound material's UsdPreviewSurface shader, or None."""
    from pxr import UsdShade

    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not material:
        return None
    shader = material.ComputeSurfaceSource()[0]
    if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
        return None
    return shader


def _anchored_asset(asset, stage) -> str:
    """The resolved path of an Sdf.AssetPath, else its authored path anchored to the stage's folder."""
    if asset.resolvedPath:
        return asset.resolvedPath
    if os.path.isabs(asset.path):
        return asset.path
    root = stage.GetRootLayer().realPath
    return os.path.normpath(os.path.join(os.path.dirname(root), asset.path)) if root else asset.path


def _rgb_of(value, fallback):
    if value is None:
        return fallback
    return tuple(float(c) for c in tuple(value)[:3])


def _uv_texture(inp, stage, where) -> TextureSpec | None:
    """The UsdUVTexture connected to a shader input, or None (not connected / another shader)."""
    from pxr import UsdShade

    if not inp or not inp.HasConnectedSource():
        return None
    info = inp.GetConnectedSources()[0][0]
    shader = UsdShade.Shader(info.source.GetPrim())
    if not shader or shader.GetIdAttr().Get() != "UsdUVTexture":
        return None
    spath = str(shader.GetPath())
    file_inp = shader.GetInput("file")
    asset = file_inp.Get() if file_inp else None
    if asset is None or not asset.path:
        raise WarpwaterError(f"{where}: UsdUVTexture {spath} has no inputs:file; author "
                             "'asset inputs:file = @texture.png@'")

    def token(name, default):
        i = shader.GetInput(name)
        v = i.Get() if i else None
        return str(v) if v else default

    varname = "st"
    st_inp = shader.GetInput("st")
    if st_inp and st_inp.HasConnectedSource():
        reader = UsdShade.Shader(st_inp.GetConnectedSources()[0][0].source.GetPrim())
        vn = reader.GetInput("varname") if reader else None
        if vn and vn.Get():
            varname = str(vn.Get())
    scale_inp, bias_inp = shader.GetInput("scale"), shader.GetInput("bias")
    return TextureSpec(file=_anchored_asset(asset, stage), shader=spath, authored=asset.path,
                       wrap_s=token("wrapS", "useMetadata"), wrap_t=token("wrapT", "useMetadata"),
                       scale=_rgb_of(scale_inp.Get() if scale_inp else None, (1.0, 1.0, 1.0)),
                       bias=_rgb_of(bias_inp.Get() if bias_inp else None, (0.0, 0.0, 0.0)),
                       color_space=token("sourceColorSpace", "auto"), channel=str(info.sourceName),
                       varname=varname)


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


def _point_samples(prim):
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
    return np.asarray(times, dtype=np.float64), np.stack(frames)


def _scenery_mesh(prim, stage) -> "MeshData | None":
    from pxr import Usd

    points, faces, normals, uv = _mesh_geometry(prim)
    if points is None or faces is None:
        return None
    where = f"USD mesh {prim.GetPath()}"
    data = MeshData(path=str(prim.GetPath()), points=points, face_indices=faces, normals=normals,
                    uv=uv, local_to_world=_world_matrix(prim), color=_bound_color(prim))
    shader = _bound_preview_surface(prim)
    if shader is not None:
        em = shader.GetInput("emissiveColor")
        data.emissive_color = _rgb_of(em.Get() if em else None, (0.0, 0.0, 0.0))
        data.diffuse_texture = _uv_texture(shader.GetInput("diffuseColor"), stage, where)
        data.emissive_texture = _uv_texture(shader.GetInput("emissiveColor"), stage, where)
    varname = "st"
    for tex in (data.diffuse_texture, data.emissive_texture):
        if tex is not None:
            varname = tex.varname
    data.face_uv = _corner_primvar(prim, varname, 2, Usd.TimeCode.EarliestTime())
    data.point_time_codes, data.point_samples = _point_samples(prim)
    return data


def _dome_spec(prim, stage) -> DomeSpec:
    from pxr import Usd, UsdLux

    light = UsdLux.DomeLight(prim) if prim.IsA(UsdLux.DomeLight) else UsdLux.DomeLight_1(prim)
    t = Usd.TimeCode.EarliestTime()
    asset = light.GetTextureFileAttr().Get(t)
    fmt = light.GetTextureFormatAttr().Get(t)
    return DomeSpec(path=str(prim.GetPath()),
                    texture_file=_anchored_asset(asset, stage) if asset is not None and asset.path else None,
                    texture_format=str(fmt) if fmt else "automatic",
                    intensity=float(light.GetIntensityAttr().Get(t)),
                    exposure=float(light.GetExposureAttr().Get(t)),
                    color=_rgb_of(light.GetColorAttr().Get(t), (1.0, 1.0, 1.0)),
                    local_to_world=_world_matrix(prim))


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
        _check_rest_surface(prim, data, where)
    data.obstacle_meshes = _obstacle_meshes(prim, data.local_to_world)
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


def _obstacle_meshes(prim, local_to_world: np.ndarray) -> list:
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
            pts, faces, _, _ = _mesh_geometry(mp)
            if pts is None or faces is None:
                raise WarpwaterError(f"{where}: mesh {mp.GetPath()} has no points or faces")
            world = np.c_[pts.astype(np.float64), np.ones(len(pts))] @ _world_matrix(mp)
            out.append((str(mp.GetPath()), (world @ to_local)[:, :3], faces))
    return out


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
    """Read a warpwater scene: water prims, first camera, first distant light, first dome light,
    scenery meshes (with their UsdPreviewSurface colours, textures and time-sampled points), timing.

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
    camera = sun = dome = None
    meshes = []
    for prim in stage.Traverse():
        if camera is None and prim.IsA(UsdGeom.Camera):
            camera = _camera_spec(prim)
        elif sun is None and prim.IsA(UsdLux.DistantLight):
            sun = _sun_spec(prim)
        elif dome is None and (prim.IsA(UsdLux.DomeLight) or prim.IsA(UsdLux.DomeLight_1)):
            dome = _dome_spec(prim, stage)
        elif prim.IsA(UsdGeom.Mesh) and not any(prim.GetPath().HasPrefix(w) for w in water_paths):
            img = UsdGeom.Imageable(prim)
            if img.ComputeVisibility() == UsdGeom.Tokens.invisible or \
                    img.ComputePurpose() in (UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                continue
            mesh = _scenery_mesh(prim, stage)
            if mesh is not None:
                meshes.append(mesh)
    return SceneData(path=path, water=water, camera=camera, sun=sun, fps=float(stage.GetTimeCodesPerSecond()),
                     start_time_code=float(stage.GetStartTimeCode()), end_time_code=float(stage.GetEndTimeCode()),
                     meshes=meshes, dome=dome)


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
