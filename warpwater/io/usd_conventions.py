"""warpwater's USD conventions: the scene specs (camera, sun, water material), their checks,
the ``warpwater:`` attribute names and the Python <-> USD value mapping of those attributes.

This module holds data and pure conversions only: it imports no other warpwater.io module
at import time (the readers, :mod:`.usd_read` and :mod:`.usd_physics`, and the writer
:mod:`.usd_write` import it). ``pxr`` (usd-core) is imported inside functions only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import WarpwaterError, check_finite, check_positive, check_range

NAMESPACE = "warpwater"
"""Prefix of every custom attribute warpwater authors (``warpwater:model``, ``warpwater:<param>``)."""

MODEL_ATTRIBUTE = f"{NAMESPACE}:model"
"""Token attribute marking a water prim; its value is a registered model name or ``"static"``."""

STATIC_MODEL = "static"
"""``warpwater:model`` value of a water mesh used as authored (no wave model)."""

USD_EXTENSIONS = (".usda", ".usdc", ".usd")
"""File extensions :class:`StageWriter` writes (``.usdz`` packages are not written)."""

SURFACE_ATTRIBUTES = ("size", "resolution", "center")
"""``warpwater:`` attributes of a water prim that shape its generated grid, not its waves."""

FILE_ATTRIBUTES = ("flow_map",)
"""``warpwater:`` attributes naming a file (``asset`` or ``string``); the reader resolves them
relative to the layer that authors them (see :func:`warpwater.io.usd_stage.resolve_asset`)."""

_INT32 = (-(2**31), 2**31 - 1)


# --------------------------------------------------------------------------------------------
# scene specs


@dataclass
class CameraSpec:
    """A perspective camera (``UsdGeom.Camera``) looking from ``position`` at ``target``.

    The USD camera looks down its local -Z with +Y up; the writer authors one matrix xformOp
    with rows (right, up', -forward, position), forward = normalize(target - position),
    right = normalize(forward x up), up' = right x forward. ``focal_length`` and the apertures
    are written unchanged as USD ``focalLength``/``horizontalAperture``/``verticalAperture``;
    only their ratio matters for a pinhole image (horizontal FOV = 2 atan(h_ap / (2 f))).
    """

    position: tuple[float, float, float] = (0.0, 10.0, -60.0)
    """Eye point [m]."""
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Point looked at [m]. Read back as position + 10 * forward."""
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)
    """Approximate up direction (re-orthogonalised against the view direction)."""
    focal_length: float = 35.0
    """Focal length [mm]."""
    horizontal_aperture: float = 36.0
    """Film width [mm]."""
    vertical_aperture: float = 20.25
    """Film height [mm] (36 x 20.25 is 16:9)."""
    clipping_range: tuple[float, float] = (0.1, 10000.0)
    """Near and far clipping distances [m], 0 < near < far."""


@dataclass
class SunSpec:
    """A sun (``UsdLux.DistantLight``): parallel light travelling along ``direction``."""

    direction: tuple[float, float, float] = (-0.3, -0.5, 0.8)
    """Direction the light travels (from the sun toward the scene); normalised on use.
    The light's local -Z axis is aligned with it."""
    intensity: float = 3.0
    """``inputs:intensity`` (USD light units, >= 0)."""
    angle: float = 0.53
    """Angular diameter of the sun disc [deg], in [0, 180]."""
    color: tuple[float, float, float] = (1.0, 0.96, 0.9)
    """Linear RGB tint, each >= 0."""


@dataclass
class WaterMaterial:
    """The water's ``UsdPreviewSurface`` inputs."""

    color: tuple[float, float, float] = (0.02, 0.12, 0.16)
    """``diffuseColor``, linear RGB in [0, 1] (the deep-water body colour)."""
    ior: float = 1.333
    """Index of refraction, >= 1 (water: 1.333)."""
    opacity: float = 0.35
    """``opacity`` in [0, 1] (0 = fully transparent)."""
    roughness: float = 0.04
    """``roughness`` in [0, 1]."""
    metallic: float = 0.0
    """``metallic`` in [0, 1]."""


def check_vec3(name: str, value) -> np.ndarray:
    """Finite 3-vector as float64, else WarpwaterError."""
    arr = check_finite(name, value)
    if arr.shape != (3,):
        raise WarpwaterError(f"{name} must be 3 numbers (x, y, z), got {value!r}")
    return arr


def check_unit_vec3(name: str, value) -> np.ndarray:
    """Normalised non-zero finite 3-vector."""
    arr = check_vec3(name, value)
    norm = float(np.linalg.norm(arr))
    if norm < 1e-12:
        raise WarpwaterError(f"{name} must be a non-zero vector, got {value!r}")
    return arr / norm


def check_color(name: str, value, hi: float | None = None) -> np.ndarray:
    """RGB triple with every channel in [0, hi]."""
    arr = check_vec3(name, value)
    check_range(name, arr, 0.0, hi)
    return arr


def check_camera(spec: CameraSpec) -> None:
    """Validate every field of a :class:`CameraSpec` (raises WarpwaterError)."""
    pos = check_vec3("camera.position", spec.position)
    tgt = check_vec3("camera.target", spec.target)
    up = check_unit_vec3("camera.up", spec.up)
    fwd = tgt - pos
    if np.linalg.norm(fwd) < 1e-9:
        raise WarpwaterError(f"camera.target must differ from camera.position, both are {tuple(pos)}")
    fwd /= np.linalg.norm(fwd)
    if np.linalg.norm(np.cross(fwd, up)) < 1e-6:
        raise WarpwaterError(
            f"camera.up {tuple(spec.up)} must not be parallel to the view direction {tuple(fwd)}")
    check_positive("camera.focal_length", spec.focal_length)
    check_positive("camera.horizontal_aperture", spec.horizontal_aperture)
    check_positive("camera.vertical_aperture", spec.vertical_aperture)
    clip = check_finite("camera.clipping_range", spec.clipping_range)
    if clip.shape != (2,) or not (0.0 < clip[0] < clip[1]):
        raise WarpwaterError(
            f"camera.clipping_range must be (near, far) with 0 < near < far, got {spec.clipping_range!r}")


def check_sun(spec: SunSpec) -> None:
    """Validate every field of a :class:`SunSpec` (raises WarpwaterError)."""
    check_unit_vec3("sun.direction", spec.direction)
    check_positive("sun.intensity", spec.intensity, allow_zero=True)
    check_range("sun.angle", spec.angle, 0.0, 180.0)
    check_color("sun.color", spec.color)


def check_material(material: WaterMaterial) -> None:
    """Validate every field of a :class:`WaterMaterial` (raises WarpwaterError)."""
    check_color("material.color", material.color, 1.0)
    check_range("material.ior", material.ior, 1.0)
    check_range("material.opacity", material.opacity, 0.0, 1.0)
    check_range("material.roughness", material.roughness, 0.0, 1.0)
    check_range("material.metallic", material.metallic, 0.0, 1.0)


# --------------------------------------------------------------------------------------------
# warpwater:* attribute type mapping (Python <-> USD)

SUPPORTED_PYTHON_TYPES = (
    "bool -> bool; int -> int (int64 if outside 32 bits); float -> double; str -> token; "
    "list/tuple of str -> token[]; list/tuple of 2 or 3 ints -> int2/int3; "
    "list/tuple of 2 or 3 numbers -> double2/double3; "
    "list/tuple of other lengths -> double[]; 1-D float ndarray -> double[]; 1-D int ndarray -> int[]; "
    "(N, 2) ndarray -> double2[]; (N, 3) ndarray -> double3[]"
)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def usd_attribute_value(name: str, value):
    """Map one model attribute to ``(Sdf value type name, USD value)``; see SUPPORTED_PYTHON_TYPES.

    Raises WarpwaterError for unsupported types, non-finite numbers and ambiguous empty lists.
    """
    from pxr import Gf, Sdf, Vt

    T = Sdf.ValueTypeNames
    where = f"model attribute {name!r}"
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (bool, np.bool_)):
        return T.Bool, bool(value)
    if isinstance(value, (int, np.integer)):
        v = int(value)
        return (T.Int if _INT32[0] <= v <= _INT32[1] else T.Int64), v
    if isinstance(value, (float, np.floating)):
        return T.Double, float(check_finite(where, value))
    if isinstance(value, str):
        return T.Token, value
    if isinstance(value, (list, tuple)):
        if not value:
            raise WarpwaterError(f"{where} is an empty {type(value).__name__}, whose USD type is ambiguous; "
                                 "pass np.zeros(0) for an empty number array or a list of str for tokens")
        if all(isinstance(v, str) for v in value):
            return T.TokenArray, Vt.TokenArray(list(value))
        if len(value) in (2, 3) and all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
                                        for v in value):
            ints = tuple(int(v) for v in value)
            if min(ints) < _INT32[0] or max(ints) > _INT32[1]:
                raise WarpwaterError(f"{where}: integer tuples must fit in 32 bits, got {value!r}")
            return (T.Int2, Gf.Vec2i(*ints)) if len(ints) == 2 else (T.Int3, Gf.Vec3i(*ints))
        if all(_is_number(v) for v in value):
            arr = check_finite(where, value)
            if len(arr) == 2:
                return T.Double2, Gf.Vec2d(*map(float, arr))
            if len(arr) == 3:
                return T.Double3, Gf.Vec3d(*map(float, arr))
            return T.DoubleArray, Vt.DoubleArray.FromNumpy(arr)
        raise WarpwaterError(f"{where} must be a list of str or a list of numbers, got {value!r}")
    if isinstance(value, np.ndarray):
        kind = value.dtype.kind
        if kind in "US" and value.ndim == 1:
            return T.TokenArray, Vt.TokenArray([str(v) for v in value])
        if kind in "iu" and value.ndim == 1:
            if value.size and (value.min() < _INT32[0] or value.max() > _INT32[1]):
                raise WarpwaterError(f"{where}: integer array values must fit in 32 bits, got range "
                                     f"[{value.min()}, {value.max()}]")
            return T.IntArray, Vt.IntArray.FromNumpy(value.astype(np.int32))
        if kind in "iuf":
            arr = check_finite(where, value)
            if arr.ndim == 1:
                return T.DoubleArray, Vt.DoubleArray.FromNumpy(arr)
            if arr.ndim == 2 and arr.shape[1] == 2:
                return T.Double2Array, Vt.Vec2dArray.FromNumpy(np.ascontiguousarray(arr))
            if arr.ndim == 2 and arr.shape[1] == 3:
                return T.Double3Array, Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(arr))
            raise WarpwaterError(f"{where}: arrays must have shape (N,), (N, 2) or (N, 3), got {arr.shape}")
        raise WarpwaterError(f"{where}: unsupported array dtype {value.dtype}; supported: {SUPPORTED_PYTHON_TYPES}")
    raise WarpwaterError(f"{where}: unsupported type {type(value).__name__} ({value!r}); "
                         f"supported: {SUPPORTED_PYTHON_TYPES}")


def _tuple(v):
    return tuple(float(x) for x in v)


# USD type name -> converter to the Python value a model's from_attributes receives. Float
# variants are accepted for hand-authored files; role types (color3f, point3f, ...) are not.
_FROM_USD = {
    "bool": bool,
    "int": int,
    "int64": int,
    "uint": int,
    "double": float,
    "float": float,
    "token": str,
    "string": str,
    "token[]": lambda v: [str(x) for x in v],
    "string[]": lambda v: [str(x) for x in v],
    "double[]": lambda v: np.array(v, dtype=np.float64),
    "float[]": lambda v: np.array(v, dtype=np.float64),
    "int[]": lambda v: np.array(v, dtype=np.int64),
    "int2": lambda v: tuple(int(x) for x in v),
    "int3": lambda v: tuple(int(x) for x in v),
    "double2": _tuple,
    "float2": _tuple,
    "double3": _tuple,
    "float3": _tuple,
    "double2[]": lambda v: np.array(v, dtype=np.float64).reshape(-1, 2),
    "float2[]": lambda v: np.array(v, dtype=np.float64).reshape(-1, 2),
    "double3[]": lambda v: np.array(v, dtype=np.float64).reshape(-1, 3),
    "float3[]": lambda v: np.array(v, dtype=np.float64).reshape(-1, 3),
}

SUPPORTED_USD_TYPES = tuple(_FROM_USD)
"""USD value types :func:`python_attribute_value` converts back."""


def python_attribute_value(attr):
    """The Python value of one authored ``warpwater:*`` ``Usd.Attribute`` (mapping of _FROM_USD).

    The value is read at the default time, else at the earliest time sample. An ``asset``
    value, and a string or token whose name ends in one of :data:`FILE_ATTRIBUTES`, becomes
    the file path resolved relative to the layer that authors it
    (:func:`warpwater.io.usd_stage.resolve_asset`).
    """
    from pxr import Usd

    type_name = str(attr.GetTypeName())
    where = f"USD attribute {attr.GetPath()}"
    is_file = type_name == "asset" or (type_name in ("string", "token")
                                       and attr.GetName().rsplit(":", 1)[-1] in FILE_ATTRIBUTES)
    conv = _FROM_USD.get(type_name)
    if conv is None and not is_file:
        raise WarpwaterError(f"{where} has unsupported type {type_name!r}; supported types: "
                             f"{', '.join(_FROM_USD)}, asset")
    value = attr.Get(Usd.TimeCode.Default())
    if value is None:
        value = attr.Get(Usd.TimeCode.EarliestTime())
    if value is None:
        raise WarpwaterError(f"{where} has no value (neither a default nor a time sample)")
    if is_file:
        from .usd_stage import resolve_asset

        return resolve_asset(attr, value, where)
    return conv(value)
