"""Units, axes, constants, validation and file helpers shared by every stage.

Conventions: SI units (metres, seconds, kilograms), right-handed, **Y up**; the still water
plane is y = 0 in world space and waves are functions of the horizontal point (x, z) and time t.
USD stages are written with ``upAxis = "Y"`` and ``metersPerUnit = 1``.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable, Iterable
from contextlib import contextmanager

import numpy as np
import warp as wp

GRAVITY = 9.81
"""Standard gravity g [m/s^2] used by the dispersion relation and by buoyancy."""

WATER_DENSITY = 1000.0
"""Density of fresh water rho [kg/m^3]."""

WATER_IOR = 1.333
"""Refractive index of water at visible wavelengths."""

RAY_BVH = "sah"
"""BVH constructor of the meshes rays are traced against (``wp.Mesh(bvh_constructor=...)``):
surface-area-heuristic trees, built once on the host (~0.16 s for 0.5M triangles on a 2-core
CPU) and refit per frame, which Warp documents as the best for queries; on a GPU Warp's own
default is the faster-to-build LBVH."""

KERNEL_OPTIONS = {"enable_backward": False, "default_grid_stride": False}
"""Warp module options of every warpwater kernel module: forward only. No kernel is
differentiated, and skipping the adjoint code cuts first-launch compile time ~2x on CPU and
~7x on CUDA (the ray-tracing module: 7.5 -> 3.5 s and 22 -> 3.2 s, sm_90, 2-core machine).
No grid-stride loop (every launch covers its domain, ``max_blocks`` is never capped): the
compiler then keeps no loop-invariant kernel arguments in registers across it (sm_90: SSR
kernel 150 -> 89 registers, wavefront trace / water / shade 107 / 139 / 123 -> 96 / 108 / 92)."""


class WarpwaterError(ValueError):
    """A bad parameter or input. The message names the parameter, the value and what is allowed."""


# --------------------------------------------------------------------------------------------
# validation


def _fmt(value) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return repr(value)
    return np.array2string(arr, threshold=8, precision=6)


def check_finite(name: str, value) -> np.ndarray:
    """Raise unless every entry of ``value`` is a finite number; return it as float64."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise WarpwaterError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)]
        raise WarpwaterError(f"{name} must be finite (no NaN or inf), got {_fmt(bad)} in {_fmt(arr)}")
    return arr


def check_positive(name: str, value, *, allow_zero: bool = False) -> np.ndarray:
    """Raise unless ``value`` is finite and > 0 (>= 0 with ``allow_zero``)."""
    arr = check_finite(name, value)
    bad = arr < 0.0 if allow_zero else arr <= 0.0
    if np.any(bad):
        rng = ">= 0" if allow_zero else "> 0"
        raise WarpwaterError(f"{name} must be {rng}, got {_fmt(arr[bad])} in {_fmt(arr)}")
    return arr


def check_range(name: str, value, lo: float | None = None, hi: float | None = None,
                *, lo_open: bool = False, hi_open: bool = False) -> np.ndarray:
    """Raise unless ``lo <= value <= hi`` (strict where ``*_open``); None means unbounded."""
    arr = check_finite(name, value)
    bad = np.zeros(arr.shape, dtype=bool)
    if lo is not None:
        bad |= (arr <= lo) if lo_open else (arr < lo)
    if hi is not None:
        bad |= (arr >= hi) if hi_open else (arr > hi)
    if np.any(bad):
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise WarpwaterError(f"{name} must be in {left}{lo_s}, {hi_s}{right}, got {_fmt(arr[bad])}")
    return arr


def check_int(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    """Raise unless ``value`` is an integer in [lo, hi]; return it as ``int``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
            value = int(value)
        else:
            raise WarpwaterError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        lo_s = "-inf" if lo is None else str(lo)
        hi_s = "inf" if hi is None else str(hi)
        raise WarpwaterError(f"{name} must be an integer in [{lo_s}, {hi_s}], got {value}")
    return value


def check_power_of_two(name: str, value, lo: int = 1, hi: int | None = None) -> int:
    """Raise unless ``value`` is a power of two in [lo, hi]."""
    n = check_int(name, value, lo, hi)
    if n & (n - 1):
        raise WarpwaterError(f"{name} must be a power of two in [{lo}, {hi or 'inf'}], got {n}")
    return n


def check_choice(name: str, value, choices: Iterable[str]) -> str:
    """Raise unless ``value`` is one of ``choices``."""
    choices = list(choices)
    if value not in choices:
        raise WarpwaterError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


def unit_directions(name: str, value) -> np.ndarray:
    """Return (N, 2) unit vectors from angles [deg] (shape (N,)) or vectors (shape (N, 2))."""
    arr = check_finite(name, value)
    if arr.ndim == 1:
        rad = np.radians(arr)
        return np.stack([np.cos(rad), np.sin(rad)], axis=-1)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise WarpwaterError(f"{name} must be angles [deg] of shape (N,) or vectors of shape (N, 2), got shape {arr.shape}")
    norm = np.linalg.norm(arr, axis=1)
    if np.any(norm < 1e-12):
        raise WarpwaterError(f"{name} must be non-zero vectors, got {_fmt(arr[norm < 1e-12])}")
    return arr / norm[:, None]


# --------------------------------------------------------------------------------------------
# devices


def resolve_device(device=None) -> wp.context.Device:
    """``None`` -> Warp's current device; a name ("cpu", "cuda:0") or Device -> that device."""
    try:
        return wp.get_device(device)
    except Exception as exc:  # Warp raises RuntimeError/ValueError depending on the case
        names = [d.alias for d in wp.get_devices()]
        raise WarpwaterError(f"device {device!r} is not available; available devices: {', '.join(names)}") from exc


def _available_bytes(device) -> int | None:
    """Free memory [bytes] a new allocation on ``device`` can use: MemAvailable of the host for
    the CPU, the card's free memory for CUDA; None when it cannot be told."""
    dev = resolve_device(device)
    if dev.is_cuda:
        try:
            return int(dev.free_memory)
        except Exception:  # noqa: BLE001 (no driver query on this build)
            return None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


MEMORY_HEADROOM = 0.8
"""Fraction of the free memory a single warpwater request may take before it is refused."""


def check_memory(name: str, nbytes: float, device=None, what: str = "") -> int:
    """Raise before allocating when ``nbytes`` (an estimate of what a request will allocate) is
    more than ``MEMORY_HEADROOM`` of the free memory of ``device``; return it as an int.

    ``name`` is the parameter that sets the size (``resolution``, ``--width``), ``what`` says what
    the memory is for. Where free memory cannot be told the request goes ahead."""
    nbytes = int(nbytes)
    free = _available_bytes(device)
    if free is not None and nbytes > MEMORY_HEADROOM * free:
        dev = resolve_device(device)
        label = f" for {what}" if what else ""
        raise WarpwaterError(
            f"{name}: needs about {format_bytes(nbytes)}{label} on {dev.alias}, but only "
            f"{format_bytes(free)} is free; choose a smaller {name}")
    return nbytes


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human-readable size (``1.5 GB``)."""
    n = float(n)
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(n) < 1000.0 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} TB"


# --------------------------------------------------------------------------------------------
# files


def check_output_path(name: str, path: str | os.PathLike) -> str:
    """Raise unless ``path``'s folder exists (or can be made) and is writable; return the path."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path)) or "."
    if os.path.isdir(path):
        raise WarpwaterError(f"{name} {path!r} is a folder; give a file path")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise WarpwaterError(f"{name} {path!r}: cannot create folder {folder!r} ({exc.strerror})") from None
    if not os.access(folder, os.W_OK):
        raise WarpwaterError(f"{name} {path!r}: folder {folder!r} is not writable")
    return path


@contextmanager
def atomic_output(path: str | os.PathLike, name: str = "output path"):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    The file at ``path`` is either the complete new file or untouched: on any exception the
    temporary file is removed and the error propagates.
    """
    path = check_output_path(name, path)
    folder = os.path.dirname(os.path.abspath(path))
    base, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".tmp{ext}", dir=folder)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the permissions of a normally created file
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_atomic(path: str | os.PathLike, writer: Callable[[str], None], name: str = "output path") -> str:
    """Call ``writer(tmp_path)`` and move the result onto ``path`` atomically; return ``path``."""
    with atomic_output(path, name) as tmp:
        writer(tmp)
    return os.fspath(path)


_REGISTER_VARIANTS: dict = {}


def with_max_registers(kernel: wp.Kernel, max_registers: int | None, device=None,
                       fast_math: bool = False) -> wp.Kernel:
    """``kernel`` built again with at most ``max_registers`` registers a CUDA thread (``__maxnreg__``:
    more warps per SM, some values spilled to local memory) and/or with CUDA fast math
    (approximate division, square root and transcendentals, denormals flushed); None / False,
    or a CPU ``device``, returns ``kernel`` itself (no second CPU build). Variants are cached, so
    a launch configuration can be chosen per call."""
    if (max_registers is None and not fast_math) or (device is not None and not wp.get_device(device).is_cuda):
        return kernel
    key = (id(kernel), None if max_registers is None else int(max_registers), bool(fast_math))
    if key not in _REGISTER_VARIANTS:
        name = kernel.key + ("" if max_registers is None else f"_r{int(max_registers)}") + ("_fm" if fast_math else "")
        kwargs = {} if max_registers is None else {"cuda_max_registers": int(max_registers)}
        options = {**KERNEL_OPTIONS, "fast_math": True} if fast_math else KERNEL_OPTIONS
        _REGISTER_VARIANTS[key] = (kernel, wp.kernel(kernel.func, name=name, module="unique",
                                                     module_options=options, **kwargs))
    return _REGISTER_VARIANTS[key][1]
