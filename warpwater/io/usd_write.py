"""StageWriter: build a warpwater USD stage in memory, then save it atomically.

Layout of a written stage::

    /World                  Xform (defaultPrim)
      /World/Water          Mesh, warpwater:model + warpwater:<param>, points/normals/extent per frame
      /World/Camera         Camera (one matrix xformOp)
      /World/Sun            DistantLight (one matrix xformOp, -Z along the light direction)
      /World/DomeLight      DomeLight (add_dome)
      /World/<scenery>      Mesh (optionally textured, optionally time-sampled points)
      /World/Looks/...      Material + UsdPreviewSurface shader per mesh
"""

from __future__ import annotations

import os

import numpy as np

from .. import __version__
from ..core import WarpwaterError, atomic_output, check_finite, check_output_path, check_positive
from .usd_conventions import (
    MODEL_ATTRIBUTE,
    NAMESPACE,
    STATIC_MODEL,
    USD_EXTENSIONS,
    CameraSpec,
    SunSpec,
    WaterMaterial,
    check_camera,
    check_color,
    check_material,
    check_sun,
    check_unit_vec3,
    check_vec3,
    usd_attribute_value,
)
from .water_optics import OPTICS_ATTRIBUTES, WaterOptics, check_optics, optics_attributes

ROOT = "/World"
LOOKS = "/World/Looks"
_RESERVED_PRIMVARS = ("st", "normals", "displayColor", "displayOpacity")


FRAME_BYTES_PER_VERTEX = 26.0
"""Bytes an in-memory USD layer holds per water vertex per frame for time-sampled ``points``
and ``normals`` (2 x 12 B of float32 vec3 plus array overhead): 24.3 B measured (usd-core 26.8,
16641 and 66049 vertices, 50-200 frames; process RSS growth), rounded up. Half of it per vec3
attribute (points, normals, velocities)."""
PRIMVAR_BYTES_PER_VERTEX = 6.5
"""The same for each extra float primvar (4 B of float32): 6.0 B measured."""
FRAME_OVERHEAD_BYTES = 4096
"""Per frame and prim: extent and the time-sample bookkeeping (an upper bound)."""


def frame_bytes(vertex_count: int, primvar_count: int = 0, vec3_count: int = 2) -> float:
    """Estimated bytes one :meth:`StageWriter.write_water_frame` of ``vertex_count`` vertices
    (``vec3_count`` vec3 attributes of points, normals, velocities; ``primvar_count`` extra float
    primvars) adds to the stage held in memory until :meth:`StageWriter.save`:
    V (FRAME_BYTES_PER_VERTEX m / 2 + k PRIMVAR_BYTES_PER_VERTEX) + overhead."""
    per_vertex = FRAME_BYTES_PER_VERTEX * vec3_count / 2 + primvar_count * PRIMVAR_BYTES_PER_VERTEX
    return vertex_count * per_vertex + FRAME_OVERHEAD_BYTES


def _points_array(name: str, value, count: int | None, width: int) -> np.ndarray:
    """(count, width) finite float array (count None = any)."""
    arr = check_finite(name, value)
    if arr.ndim != 2 or arr.shape[1] != width or (count is not None and arr.shape[0] != count):
        n = "N" if count is None else str(count)
        raise WarpwaterError(f"{name} must have shape ({n}, {width}), got {arr.shape}")
    return arr


def _frame_array(name: str, value, count: int, width: int) -> np.ndarray:
    """A C-contiguous float32 (count, width) array ((count,) for width 0) of finite values: the
    caller's array itself when it already is one (no copy), else a float32 copy."""
    if isinstance(value, np.ndarray) and value.dtype == np.float32 and value.flags.c_contiguous:
        arr = value
    else:
        try:
            arr = np.ascontiguousarray(value, dtype=np.float32)
        except (TypeError, ValueError):
            check_finite(name, value)  # raises: not numbers
            raise
    shape = (count,) if width == 0 else (count, width)
    if arr.shape != shape:
        n = "N" if count is None else str(count)
        raise WarpwaterError(f"{name} must have shape ({n}{', ' + str(width) if width else ','}), got {arr.shape}")
    if not np.isfinite(arr).all():
        check_finite(name, value)  # names the bad entries
        raise WarpwaterError(f"{name} must be finite in float32 (|value| < 3.4e38), got {value!r}")
    return arr


def _face_array(name: str, value, vertex_count: int) -> np.ndarray:
    """(F, 3) int32 triangle indices, each in [0, vertex_count)."""
    arr = np.asarray(value)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] == 0:
        raise WarpwaterError(f"{name} must have shape (F, 3) with F >= 1 (triangles), got {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise WarpwaterError(f"{name} must be an integer array, got dtype {arr.dtype}")
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0 or hi >= vertex_count:
        raise WarpwaterError(f"{name} must index vertices in [0, {vertex_count - 1}], got range [{lo}, {hi}]")
    return arr.astype(np.int32)


def _affine(name: str, value) -> np.ndarray:
    """A finite (4, 4) affine matrix in row-vector convention (last column (0, 0, 0, 1))."""
    m = check_finite(name, value)
    if m.shape != (4, 4) or np.any(m[:3, 3] != 0) or m[3, 3] != 1:
        raise WarpwaterError(f"{name} must be a (4, 4) affine matrix in row-vector convention "
                             f"(last column (0, 0, 0, 1)), got {m.tolist()}")
    return m


def _extent(points: np.ndarray):
    """Vt.Vec3fArray [min, max] of (N, 3) points; the columns reduced from a transposed copy
    (numpy's axis-0 reduction of an (N, 3) array is ~40x slower: 5 ms at 66k points)."""
    from pxr import Vt

    cols = np.ascontiguousarray(np.asarray(points).T)
    return Vt.Vec3fArray.FromNumpy(np.stack([cols.min(axis=1), cols.max(axis=1)]).astype(np.float32))


def _vec3f(arr: np.ndarray):
    from pxr import Vt

    return Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(arr, dtype=np.float32))


def _frame_matrix(x: np.ndarray, y: np.ndarray, z: np.ndarray, t: np.ndarray):
    """Gf.Matrix4d with rows (x, y, z, t): local axes and origin in world (row-vector convention)."""
    from pxr import Gf

    m = np.zeros((4, 4))
    m[0, :3], m[1, :3], m[2, :3], m[3, :3] = x, y, z, t
    m[3, 3] = 1.0
    return Gf.Matrix4d(m.tolist())


def camera_matrix(spec: CameraSpec):
    """Camera-to-world matrix: rows (right, up', -forward, position), forward = normalize(target - position)."""
    pos = check_vec3("camera.position", spec.position)
    fwd = check_vec3("camera.target", spec.target) - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, check_unit_vec3("camera.up", spec.up))
    right /= np.linalg.norm(right)
    return _frame_matrix(right, np.cross(right, fwd), -fwd, pos)


def sun_matrix(spec: SunSpec):
    """Light-to-world rotation whose -Z row is the normalised light direction d."""
    d = check_unit_vec3("sun.direction", spec.direction)
    z = -d
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return _frame_matrix(x, np.cross(z, x), z, np.zeros(3))


class StageWriter:
    """Write water, camera, sun and scenery to one USD file (.usda text, .usdc or .usd binary).

    Typical use::

        w = StageWriter("out/ocean.usda", fps=30)
        w.add_water("/World/Water", faces, uv, model.to_attributes(), model.model_name)
        for i, t in enumerate(times):
            w.write_water_frame("/World/Water", i, points, normals)
        w.add_camera(CameraSpec()); w.add_sun(SunSpec()); w.save()

    Time codes are frame numbers: seconds = time_code / fps. The stage stays in memory (``stage``)
    until :meth:`save` exports it to a temporary file beside ``path`` and renames it into place.
    """

    def __init__(self, path: str | os.PathLike, fps: float = 24.0, start_time_code: float = 0.0):
        """Start an in-memory stage with the warpwater metadata and the /World root.

        Args:
            path: output file; its folder must be writable (checked now, before any work).
            fps: frames (= time codes) per second [1/s], > 0.
            start_time_code: the stage's startTimeCode until frames are written or
                :meth:`set_time_range` is called.
        """
        from pxr import Usd, UsdGeom

        self.path = check_output_path("path", path)
        ext = os.path.splitext(self.path)[1].lower()
        if ext not in USD_EXTENSIONS:
            raise WarpwaterError(f"path {self.path!r} must end in one of {', '.join(USD_EXTENSIONS)}, got {ext!r}")
        self.fps = float(check_positive("fps", fps))
        self.start_time_code = float(check_finite("start_time_code", start_time_code))
        self._time_range: tuple[float, float] | None = None
        self._frames: set[float] = set()
        self._water: dict[str, int] = {}  # prim path -> vertex count
        self._meshes: dict = {}  # prim path -> UsdGeom.Mesh (looked up once)
        self._materials = 0

        stage = Usd.Stage.CreateInMemory(f"warpwater{ext}")
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(self.fps)
        stage.SetFramesPerSecond(self.fps)
        stage.SetStartTimeCode(self.start_time_code)
        stage.SetEndTimeCode(self.start_time_code)
        world = UsdGeom.Xform.Define(stage, ROOT)
        stage.SetDefaultPrim(world.GetPrim())
        stage.GetRootLayer().documentation = f"Written by warpwater {__version__}"
        self._stage = stage

    @property
    def stage(self):
        """The ``Usd.Stage`` being built (in memory until :meth:`save`)."""
        return self._stage

    # -- prims ---------------------------------------------------------------------------------
    def _new_prim_path(self, prim_path: str):
        """Check ``prim_path`` is a new absolute prim path under /World; define missing parents as Xforms."""
        from pxr import Sdf, UsdGeom

        if not isinstance(prim_path, str) or not Sdf.Path.IsValidPathString(prim_path):
            raise WarpwaterError(f"prim_path must be a USD prim path such as '/World/Water', got {prim_path!r}")
        path = Sdf.Path(prim_path)
        if not path.IsAbsolutePath() or not path.IsPrimPath() or not path.HasPrefix(Sdf.Path(ROOT)) \
                or path == Sdf.Path(ROOT):
            raise WarpwaterError(f"prim_path must be an absolute prim path below {ROOT}, got {prim_path!r}")
        if self._stage.GetPrimAtPath(path):
            raise WarpwaterError(f"prim_path {prim_path!r} is already defined in this stage")
        for parent in reversed(path.GetParentPath().GetPrefixes()):
            prim = self._stage.GetPrimAtPath(parent)
            if not prim:
                continue
            if prim.IsA(UsdGeom.Gprim):
                raise WarpwaterError(f"prim_path {prim_path!r} lies below the gprim {parent}; "
                                     "USD does not allow gprims to be nested")
            break
        for parent in path.GetParentPath().GetPrefixes():
            if not self._stage.GetPrimAtPath(parent):
                UsdGeom.Xform.Define(self._stage, parent)
        return path

    def _material(self, prim, name: str, color, opacity: float, ior: float, roughness: float, metallic: float,
                  emissive=None, textures: dict | None = None):
        """Define /World/Looks/<name>_<n> (Material + UsdPreviewSurface) and bind it to ``prim``;
        ``textures``: preview-surface input name -> a ``usd_read.TextureSpec`` (UsdUVTexture)."""
        from pxr import Gf, Sdf, UsdGeom, UsdShade

        if not self._stage.GetPrimAtPath(LOOKS):
            UsdGeom.Scope.Define(self._stage, LOOKS)
        self._materials += 1
        mat_path = f"{LOOKS}/{name}_{self._materials}"
        material = UsdShade.Material.Define(self._stage, mat_path)
        shader = UsdShade.Shader.Define(self._stage, f"{mat_path}/PreviewSurface")
        shader.CreateIdAttr("UsdPreviewSurface")
        F = Sdf.ValueTypeNames
        shader.CreateInput("diffuseColor", F.Color3f).Set(Gf.Vec3f(*map(float, color)))
        shader.CreateInput("opacity", F.Float).Set(float(opacity))
        shader.CreateInput("ior", F.Float).Set(float(ior))
        shader.CreateInput("roughness", F.Float).Set(float(roughness))
        shader.CreateInput("metallic", F.Float).Set(float(metallic))
        if emissive is not None:
            shader.CreateInput("emissiveColor", F.Color3f).Set(Gf.Vec3f(*map(float, emissive)))
        for k, (input_name, tex) in enumerate((textures or {}).items()):
            self._texture(mat_path, k, shader.GetInput(input_name), tex)
        material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)
        gprim = UsdGeom.Gprim(prim)
        gprim.CreateDisplayColorAttr().Set([Gf.Vec3f(*map(float, color))])
        gprim.CreateDisplayOpacityAttr().Set([float(opacity)])
        return material

    def _texture(self, mat_path: str, k: int, target, tex) -> None:
        """A UsdUVTexture (file, wraps, scale, bias, colour space) reading the primvar
        ``tex.varname`` through a UsdPrimvarReader_float2, its ``tex.channel`` output feeding ``target``."""
        from pxr import Gf, Sdf, UsdShade

        F = Sdf.ValueTypeNames
        reader = UsdShade.Shader.Define(self._stage, f"{mat_path}/TexCoords_{k}")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", F.String).Set(str(tex.varname))
        texture = UsdShade.Shader.Define(self._stage, f"{mat_path}/Texture_{k}")
        texture.CreateIdAttr("UsdUVTexture")
        texture.CreateInput("file", F.Asset).Set(Sdf.AssetPath(os.fspath(tex.file)))
        texture.CreateInput("st", F.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
        for name, value in (("wrapS", tex.wrap_s), ("wrapT", tex.wrap_t), ("sourceColorSpace", tex.color_space)):
            texture.CreateInput(name, F.Token).Set(str(value))
        texture.CreateInput("scale", F.Float4).Set(Gf.Vec4f(*map(float, tex.scale), 1.0))
        texture.CreateInput("bias", F.Float4).Set(Gf.Vec4f(*map(float, tex.bias), 0.0))
        channel = str(tex.channel)
        out = texture.CreateOutput(channel, F.Float3 if channel == "rgb" else F.Float)
        target.ConnectToSource(out)

    def _define_mesh(self, path, face_indices: np.ndarray, uv: np.ndarray | None):
        from pxr import Sdf, UsdGeom, Vt

        mesh = UsdGeom.Mesh.Define(self._stage, path)
        mesh.CreateFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(face_indices), 3, np.int32)))
        mesh.CreateFaceVertexIndicesAttr().Set(Vt.IntArray.FromNumpy(face_indices.reshape(-1)))
        mesh.CreateSubdivisionSchemeAttr().Set(UsdGeom.Tokens.none)
        mesh.CreateDoubleSidedAttr().Set(True)
        if uv is not None:
            st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                         UsdGeom.Tokens.vertex)
            st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(uv, dtype=np.float32)))
        return mesh

    def add_water(self, prim_path: str, face_indices: np.ndarray, uv: np.ndarray,
                  model_attributes: dict | None, model_name: str,
                  material: WaterMaterial | None = None, rest_points: np.ndarray | None = None,
                  rest_normals: np.ndarray | None = None, local_to_world: np.ndarray | None = None,
                  optics=None) -> None:
        """Define the water mesh: topology, UVs, material, optics and the wave model's attributes.

        Args:
            prim_path: new prim below /World, e.g. "/World/Water".
            face_indices: (F, 3) int triangles into the V vertices (counter-clockwise seen from
                the side the normals point to: USD's default rightHanded orientation).
            uv: (V, 2) texture coordinates, authored as ``primvars:st`` (texCoord2f[], vertex).
            model_attributes: ``model.to_attributes()``; each entry becomes ``warpwater:<name>``.
            model_name: ``model.model_name`` (authored as token ``warpwater:model``), or "static"
                for a mesh used as authored (then ``model_attributes`` must be empty).
            material: UsdPreviewSurface inputs, bound as a material; None binds no material
                (renderers then use their own default water, as for a scene whose water has no
                material) and authors only ``primvars:displayColor``/``displayOpacity`` of the
                default :class:`WaterMaterial` as a hint for viewers.
            rest_points: (V, 3) rest positions [m] (the surface a wave model displaces), authored
                as the untimed default of ``points`` (and ``extent``): the stage can be read and
                simulated again with the same result.
            rest_normals: (V, 3) normals of the rest surface, the untimed default of ``normals``.
            local_to_world: optional (4, 4) prim transform, row-vector convention (world =
                [p, 1] @ M), authored as ``xformOp:transform``; points are in this frame.
            optics: a :class:`~warpwater.io.water_optics.WaterOptics` or None; its set fields
                are authored as ``warpwater:optics`` (token), ``warpwater:ior``,
                ``warpwater:phase_g`` (double), ``warpwater:absorption`` and
                ``warpwater:scattering`` (double3, 1/m), so a renderer reads the same optics back.
        """
        from pxr import Gf, Sdf, UsdGeom

        from ..waves.base import registered_models

        models = registered_models()

        if material is not None:
            check_material(material)
        if optics is not None:
            if not isinstance(optics, WaterOptics):
                raise WarpwaterError(f"optics must be a WaterOptics or None, got {type(optics).__name__}")
            check_optics(optics)
        if not isinstance(model_name, str) or not (model_name == STATIC_MODEL or model_name in models):
            known = ", ".join(sorted([STATIC_MODEL, *models]))
            raise WarpwaterError(f"model_name must be one of {known}; got {model_name!r}")
        attrs = dict(model_attributes or {})
        if model_name == STATIC_MODEL and attrs:
            raise WarpwaterError(f"model_name 'static' takes no model_attributes, got {sorted(attrs)}")
        typed = {}
        for name, value in attrs.items():
            if not isinstance(name, str) or not Sdf.Path.IsValidNamespacedIdentifier(name) or name == "model":
                raise WarpwaterError(f"model attribute names must be identifiers, optionally namespaced "
                                     f"with ':' (e.g. 'gerstner:wavelengths'), and not 'model'; got {name!r}")
            if name in OPTICS_ATTRIBUTES:
                raise WarpwaterError(f"model attribute {name!r} is a water optics name; pass optics=WaterOptics(...)")
            typed[name] = usd_attribute_value(name, value)
        uv = _points_array("uv", uv, None, 2)
        count = uv.shape[0]
        faces = _face_array("face_indices", face_indices, count)
        if rest_points is not None:
            rest_points = _points_array("rest_points", rest_points, count, 3)
        if rest_normals is not None:
            rest_normals = _points_array("rest_normals", rest_normals, count, 3)
        local_to_world = None if local_to_world is None else _affine("local_to_world", local_to_world)
        path = self._new_prim_path(prim_path)

        mesh = self._define_mesh(path, faces, uv)
        prim = mesh.GetPrim()
        if local_to_world is not None:
            mesh.AddTransformOp().Set(Gf.Matrix4d(local_to_world.tolist()))
        if rest_points is not None:
            mesh.CreatePointsAttr().Set(_vec3f(rest_points))
            mesh.CreateExtentAttr().Set(_extent(rest_points))
        if rest_normals is not None:
            mesh.CreateNormalsAttr().Set(_vec3f(rest_normals))
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        prim.CreateAttribute(MODEL_ATTRIBUTE, Sdf.ValueTypeNames.Token, custom=True).Set(model_name)
        for name, (type_name, value) in typed.items():
            prim.CreateAttribute(f"{NAMESPACE}:{name}", type_name, custom=True).Set(value)
        for name, value in optics_attributes(optics).items():
            type_name = Sdf.ValueTypeNames.Token if name == "optics" else \
                Sdf.ValueTypeNames.Double3 if name in ("absorption", "scattering") else Sdf.ValueTypeNames.Double
            prim.CreateAttribute(f"{NAMESPACE}:{name}", type_name, custom=True).Set(
                Gf.Vec3d(*value) if name in ("absorption", "scattering") else value)
        if material is not None:
            self._material(prim, f"{path.name}_material", material.color, material.opacity, material.ior,
                           material.roughness, material.metallic)
        else:  # no material: what a renderer sees is its default water; viewers get a colour hint
            hint = WaterMaterial()
            gprim = UsdGeom.Gprim(prim)
            gprim.CreateDisplayColorAttr().Set([Gf.Vec3f(*map(float, hint.color))])
            gprim.CreateDisplayOpacityAttr().Set([float(hint.opacity)])
        self._water[str(path)] = count

    def write_water_frame(self, prim_path: str, time_code: float, points: np.ndarray, normals: np.ndarray | None,
                          primvars: dict[str, np.ndarray] | None = None, velocities: np.ndarray | None = None) -> None:
        """Author one frame: ``points``, ``extent``, and when given ``normals`` (vertex),
        ``velocities`` and extra primvars, at ``time_code``.

        Args:
            prim_path: a prim defined by :meth:`add_water`.
            time_code: frame number (seconds * fps).
            points: (V, 3) displaced positions [m], in the prim's local frame.
            normals: (V, 3) unit normals, or None (not authored).
            primvars: extra per-vertex float values, name -> (V,) array, authored as time-sampled
                ``primvars:<name>`` (float[], vertex), e.g. {"foam": foam}.
            velocities: (V, 3) point velocities [m/s] in the local frame like ``points``, or None;
                authored as ``velocities`` (UsdGeom.PointBased: stage units per second; the
                stage is in metres, so m/s).

        Arrays already float32 and C-contiguous are handed to USD without a copy.
        """
        from pxr import Sdf, UsdGeom, Vt

        entry = self._water.get(prim_path) if isinstance(prim_path, str) else None
        if entry is None:
            raise WarpwaterError(f"prim_path {prim_path!r} is not a water prim of this writer; "
                                 f"call add_water first (water prims: {sorted(self._water) or 'none'})")
        count = entry
        t = float(check_finite("time_code", time_code))
        points = _frame_array("points", points, count, 3)
        normals = None if normals is None else _frame_array("normals", normals, count, 3)
        velocities = None if velocities is None else _frame_array("velocities", velocities, count, 3)
        extra = {}
        for name, values in (primvars or {}).items():
            if not isinstance(name, str) or not Sdf.Path.IsValidIdentifier(name) or name in _RESERVED_PRIMVARS:
                raise WarpwaterError(f"primvar names must be identifiers other than {_RESERVED_PRIMVARS}, got {name!r}")
            arr = _frame_array(f"primvars[{name!r}]", values, count, 0)
            extra[name] = arr

        mesh = self._meshes.get(prim_path)
        if mesh is None:
            mesh = self._meshes[prim_path] = UsdGeom.Mesh(self._stage.GetPrimAtPath(prim_path))
        mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points), t)
        if normals is not None:
            normals_attr = mesh.GetNormalsAttr()
            if not normals_attr.HasAuthoredValue() and not normals_attr.GetNumTimeSamples():
                mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
            normals_attr.Set(Vt.Vec3fArray.FromNumpy(normals), t)
        if velocities is not None:
            mesh.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(velocities), t)
        mesh.GetExtentAttr().Set(_extent(points), t)
        if extra:
            pv_api = UsdGeom.PrimvarsAPI(mesh)
            for name, arr in extra.items():
                pv = pv_api.GetPrimvar(name)
                if not pv:
                    pv = pv_api.CreatePrimvar(name, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
                pv.Set(Vt.FloatArray.FromNumpy(arr), t)
        self._frames.add(t)

    def add_camera(self, spec: CameraSpec | None = None, prim_path: str = "/World/Camera") -> None:
        """Define a perspective ``UsdGeom.Camera`` (see :class:`CameraSpec` for the transform)."""
        from pxr import Gf, UsdGeom

        spec = spec or CameraSpec()
        check_camera(spec)
        path = self._new_prim_path(prim_path)
        cam = UsdGeom.Camera.Define(self._stage, path)
        cam.AddTransformOp().Set(camera_matrix(spec))
        cam.CreateProjectionAttr().Set(UsdGeom.Tokens.perspective)
        cam.CreateFocalLengthAttr().Set(float(spec.focal_length))
        cam.CreateHorizontalApertureAttr().Set(float(spec.horizontal_aperture))
        cam.CreateVerticalApertureAttr().Set(float(spec.vertical_aperture))
        cam.CreateClippingRangeAttr().Set(Gf.Vec2f(*map(float, spec.clipping_range)))

    def add_sun(self, spec: SunSpec | None = None, prim_path: str = "/World/Sun") -> None:
        """Define a ``UsdLux.DistantLight`` whose -Z axis points along ``spec.direction``."""
        from pxr import Gf, UsdLux

        spec = spec or SunSpec()
        check_sun(spec)
        path = self._new_prim_path(prim_path)
        light = UsdLux.DistantLight.Define(self._stage, path)
        light.AddTransformOp().Set(sun_matrix(spec))
        light.CreateIntensityAttr().Set(float(spec.intensity))
        light.CreateAngleAttr().Set(float(spec.angle))
        light.CreateColorAttr().Set(Gf.Vec3f(*map(float, spec.color)))

    def add_dome(self, spec, prim_path: str = "/World/DomeLight") -> None:
        """Define a ``UsdLux.DomeLight`` from a ``usd_read.DomeSpec`` (texture file written as its
        resolved path, format, intensity, exposure, colour, transform)."""
        from pxr import Gf, Sdf, UsdLux

        m = _affine("dome.local_to_world", spec.local_to_world)
        path = self._new_prim_path(prim_path)
        light = UsdLux.DomeLight.Define(self._stage, path)
        light.AddTransformOp().Set(Gf.Matrix4d(m.tolist()))
        if spec.texture_file:
            light.CreateTextureFileAttr().Set(Sdf.AssetPath(os.fspath(spec.texture_file)))
        light.CreateTextureFormatAttr().Set(str(spec.texture_format))
        light.CreateIntensityAttr().Set(float(check_finite("dome.intensity", spec.intensity)))
        light.CreateExposureAttr().Set(float(check_finite("dome.exposure", spec.exposure)))
        light.CreateColorAttr().Set(Gf.Vec3f(*map(float, check_color("dome.color", spec.color, None))))

    def add_mesh(self, prim_path: str, points: np.ndarray, face_indices: np.ndarray,
                 normals: np.ndarray | None = None, uv: np.ndarray | None = None,
                 color=(0.5, 0.5, 0.5), local_to_world: np.ndarray | None = None, emissive_color=None,
                 diffuse_texture=None, emissive_texture=None, face_uv: np.ndarray | None = None,
                 point_time_codes=None, point_samples: np.ndarray | None = None) -> None:
        """Define static scenery: a triangle mesh with its own UsdPreviewSurface (diffuse ``color``).

        Args:
            points: (V, 3) positions [m] in the mesh's frame; face_indices: (F, 3) int;
                normals: optional (V, 3) (vertex interpolation); uv: optional (V, 2)
                (``primvars:st``); color: RGB in [0, 1].
            local_to_world: optional (4, 4) matrix, row-vector convention (world = [p, 1] @ M,
                translation in the last row, as :class:`MeshData` gives it), authored as the
                mesh's xformOp:transform. Parents the writer creates are identity Xforms.
            emissive_color: RGB ``emissiveColor`` (None: not authored, black).
            diffuse_texture, emissive_texture: ``usd_read.TextureSpec`` of a UsdUVTexture feeding
                diffuseColor / emissiveColor (its file written as the resolved path).
            face_uv: (F, 3, 2) texture coordinates per triangle corner, authored as the
                faceVarying primvar the textures read (``varname``, default ``st``).
            point_time_codes, point_samples: (T,) time codes and (T, V, 3) points of an animated
                mesh, authored as time samples of ``points``.
        """
        from pxr import Gf, Sdf, UsdGeom, Vt

        points = _points_array("points", points, None, 3)
        count = points.shape[0]
        faces = _face_array("face_indices", face_indices, count)
        normals = None if normals is None else _points_array("normals", normals, count, 3)
        uv = None if uv is None else _points_array("uv", uv, count, 2)
        color = check_color("color", color, 1.0)
        emissive = None if emissive_color is None else check_color("emissive_color", emissive_color, None)
        if local_to_world is not None:
            local_to_world = _affine("local_to_world", local_to_world)
        textures = {k: v for k, v in (("diffuseColor", diffuse_texture), ("emissiveColor", emissive_texture))
                    if v is not None}
        varnames = {str(t.varname) for t in textures.values()}
        if face_uv is not None:
            face_uv = check_finite("face_uv", face_uv)
            if face_uv.shape != (faces.shape[0], 3, 2):
                raise WarpwaterError(f"face_uv must have shape ({faces.shape[0]}, 3, 2), got {face_uv.shape}")
        if textures and (face_uv is None or len(varnames) != 1):
            raise WarpwaterError("a textured mesh needs face_uv, and its textures one primvar name, got "
                                 f"{sorted(varnames)} and face_uv {'None' if face_uv is None else 'given'}")
        if point_samples is not None:
            point_time_codes = check_finite("point_time_codes", point_time_codes).reshape(-1)
            point_samples = check_finite("point_samples", point_samples)
            if point_samples.shape != (point_time_codes.size, count, 3):
                raise WarpwaterError(f"point_samples must have shape ({point_time_codes.size}, {count}, 3), "
                                     f"got {point_samples.shape}")
        path = self._new_prim_path(prim_path)
        mesh = self._define_mesh(path, faces, None if face_uv is not None and "st" in varnames else uv)
        if local_to_world is not None:
            mesh.AddTransformOp().Set(Gf.Matrix4d(local_to_world.tolist()))
        mesh.CreatePointsAttr().Set(_vec3f(points))
        mesh.CreateExtentAttr().Set(_extent(points))
        for tc, pts in zip(() if point_samples is None else point_time_codes, () if point_samples is None
                           else point_samples):
            mesh.GetPointsAttr().Set(_vec3f(pts), float(tc))
            mesh.GetExtentAttr().Set(_extent(pts), float(tc))
        if normals is not None:
            mesh.CreateNormalsAttr().Set(_vec3f(normals))
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        if face_uv is not None and textures:
            pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(varnames.pop(), Sdf.ValueTypeNames.TexCoord2fArray,
                                                         UsdGeom.Tokens.faceVarying)
            pv.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(face_uv.reshape(-1, 2), dtype=np.float32)))
        self._material(mesh.GetPrim(), f"{path.name}_material", color, 1.0, 1.5, 0.5, 0.0, emissive, textures)

    # -- time and output -------------------------------------------------------------------------
    def set_time_range(self, start: float, end: float) -> None:
        """Set start/end time codes explicitly (default: the first and last frame written)."""
        start = float(check_finite("start", start))
        end = float(check_finite("end", end))
        if end < start:
            raise WarpwaterError(f"end must be >= start ({start}), got {end}")
        self._time_range = (start, end)

    def _apply_time_range(self) -> None:
        if self._time_range is not None:
            start, end = self._time_range
        elif self._frames:
            start, end = min(self._frames), max(self._frames)
        else:
            start = end = self.start_time_code
        self._stage.SetStartTimeCode(start)
        self._stage.SetEndTimeCode(end)

    def _export(self, tmp: str) -> None:
        from pxr import Tf

        try:
            ok = self._stage.GetRootLayer().Export(tmp)
        except Tf.ErrorException as exc:
            raise WarpwaterError(f"path {self.path!r}: USD export failed: {' '.join(str(exc).split())}") from None
        if not ok:
            raise WarpwaterError(f"path {self.path!r}: USD export failed")

    def save(self) -> str:
        """Write the stage to ``path`` atomically (temp file beside it, then ``os.replace``); return ``path``."""
        self._apply_time_range()
        with atomic_output(self.path, "path") as tmp:
            self._export(tmp)
        return self.path
