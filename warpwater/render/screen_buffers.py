"""Frame buffers of the screen-space passes (SSR, probe, traced and planar reflections,
screen-space refraction), checked and brought to the pass's device: :func:`as_buffer` one array,
:func:`frame_buffers` a buffer dict (the keys of :mod:`warpwater.render.ssr`, or a
``Renderer.buffers`` dict with its aliases). Numpy arrays (``(H, W, 3)`` float for vec3,
``(H, W)`` float / int) or Warp arrays on the pass's device are accepted; a Warp array of the
wrong dtype, shape or device is an error, never converted.
"""

import numpy as np
import warp as wp

from ..core import WarpwaterError
from .camera import Camera

_KINDS = {"vec3": (wp.vec3, np.float32, 3), "float": (wp.float32, np.float32, 0), "int": (wp.int32, np.int32, 0)}


def as_buffer(name: str, value, kind: str, shape: tuple[int, int], device) -> wp.array:
    """``value`` (numpy or wp.array) as an ``(H, W)`` Warp array of ``kind`` on ``device``; clear
    errors for wrong shapes, dtypes or devices (no silent conversion of Warp arrays)."""
    dtype, np_dtype, comps = _KINDS[kind]
    want = f"({shape[0]}, {shape[1]}{', 3' if comps else ''})"
    if isinstance(value, wp.array):
        if value.dtype != dtype or value.ndim != 2:
            raise WarpwaterError(f"buffer {name} must be a 2-D wp.array of {dtype.__name__}, got ndim={value.ndim}, "
                                 f"dtype={getattr(value.dtype, '__name__', value.dtype)}")
        if tuple(value.shape) != tuple(shape):
            raise WarpwaterError(f"buffer {name} has shape {tuple(value.shape)}, expected {tuple(shape)}")
        if value.device != device:
            raise WarpwaterError(f"buffer {name} lives on {value.device}, the pass on {device}")
        return value
    arr = np.asarray(value)
    if arr.dtype.kind not in ("f", "i", "u", "b"):
        raise WarpwaterError(f"buffer {name} must be numeric, got dtype {arr.dtype}")
    if kind == "int" and arr.dtype.kind == "f":
        raise WarpwaterError(f"buffer {name} must be an integer (0/1) array, got dtype {arr.dtype}")
    expect = shape + ((3,) if comps else ())
    if arr.shape != expect:
        raise WarpwaterError(f"buffer {name} has shape {arr.shape}, expected {want}")
    if kind != "int":
        bad = np.isnan(arr) if kind == "float" else ~np.isfinite(arr)
        if np.any(bad):
            raise WarpwaterError(f"buffer {name} contains {'NaN' if kind == 'float' else 'non-finite'} values")
    return wp.array(np.ascontiguousarray(arr, np_dtype), dtype=dtype, device=device)


def frame_buffers(buffers: dict, camera: Camera, device, names=("color", "depth", "position", "normal", "mask")):
    """Validate an external buffer dict (the keys of :mod:`warpwater.render.ssr`, or a ``Renderer.buffers`` dict)
    for ``camera``."""
    aliases = {"color": "scene_color", "position": "water_position", "normal": "water_normal", "mask": "water_mask"}
    kinds = {"color": "vec3", "depth": "float", "position": "vec3", "normal": "vec3", "mask": "int",
             "fresnel": "float"}
    shape = (camera.height, camera.width)
    out = {}
    for n in names:
        # a Renderer.buffers dict: its "color" is the final frame, reflect "scene_color"
        key = aliases[n] if n in aliases and aliases[n] in buffers else n
        if n == "fresnel" and key not in buffers:
            key = "water_fresnel"
        if key not in buffers:
            raise WarpwaterError(f"buffers must contain {n!r} (or {aliases.get(n, 'water_' + n)!r}); got {sorted(buffers)}")
        out[n] = as_buffer(n, buffers[key], kinds[n], shape, device)
    return out


def _zeros(shape, dtype, device):
    return wp.zeros(shape, dtype=dtype, device=device)
