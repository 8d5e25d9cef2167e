"""Units, axes, constants, validation and file helpers shared by every stage.

Conventions: SI units (metres, seconds, kilograms), right-handed, **Y up**; the still water
plane is y = 0 in world space and waves are functions of the horizontal point (x, z) and time t.
USD stages are written with ``upAxis = "Y"`` and ``metersPerUnit = 1``.
"""

from __future__ import annotations

import math
import os
import secrets
from collections.abc import Callable, Iterable
from contextlib import contextmanager

import numpy as np
import warp as wp

from . import compile_note

compile_note.enable()  # a first run says once that kernels are compiling (WARPWATER_COMPILE_NOTE=0: not)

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


def _num(x) -> str:
    """One number as plain text: ``-5``, ``0.25``, ``1e+30``, ``nan``."""
    x = float(x)
    if math.isfinite(x) and x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return f"{x:.6g}"


def _fmt(value, limit: int = 8) -> str:
    """``value`` for a message: plain numbers (``-5``, ``[-5, 2]``), at most ``limit`` of them."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return repr(value)
    if arr.ndim == 0:
        return _num(arr)
    flat = arr.ravel()
    text = ", ".join(_num(v) for v in flat[:limit])
    if flat.size > limit:
        text += f", ... ({flat.size} values)"
    return f"[{text}]"


def _got(arr: np.ndarray, bad: np.ndarray) -> str:
    """``got X`` for a scalar, ``got [bad values] in [all values]`` for an array."""
    if arr.ndim == 0:
        return f"got {_fmt(arr)}"
    return f"got {_fmt(arr[bad])} in {_fmt(arr)}" if arr.size > 1 else f"got {_fmt(arr)}"


def check_finite(name: str, value) -> np.ndarray:
    """Raise unless every entry of ``value`` is a finite number; return it as float64."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise WarpwaterError(f"{name} must be a number or an array of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise WarpwaterError(f"{name} must be finite (no NaN or inf), {_got(arr, ~np.isfinite(arr))}")
    return arr


def check_positive(name: str, value, *, allow_zero: bool = False) -> np.ndarray:
    """Raise unless ``value`` is finite and > 0 (>= 0 with ``allow_zero``)."""
    arr = check_finite(name, value)
    bad = arr < 0.0 if allow_zero else arr <= 0.0
    if np.any(bad):
        rng = ">= 0" if allow_zero else "> 0"
        raise WarpwaterError(f"{name} must be {rng}, {_got(arr, bad)}")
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
        raise WarpwaterError(f"{name} must be in {left}{lo_s}, {hi_s}{right}, {_got(arr, bad)}")
    return arr


def check_int(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    """Raise unless ``value`` is an integer in [lo, hi]; return it as ``int``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
            value = int(value)
        else:
            shown = _fmt(value) if isinstance(value, (float, np.floating)) else repr(value)
            raise WarpwaterError(f"{name} must be an integer, got {shown}")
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


def check_names(name: str, values, allowed, what: str) -> frozenset:
    """``values`` (a name or an iterable of names from ``allowed``) as a frozenset, or one clear
    error naming ``name`` and the allowed names (``what``: e.g. "wave output")."""
    allowed = list(allowed)
    if isinstance(values, str):
        values = (values,)
    try:
        items = list(values)
    except TypeError:
        raise WarpwaterError(f"{name} must be names from {', '.join(allowed)}, got {values!r}") from None
    bad = [o for o in items if not isinstance(o, str) or o not in allowed]
    if bad:
        raise WarpwaterError(f"{name}: unknown {what}(s) {bad}; allowed: {', '.join(allowed)}")
    return frozenset(items)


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


def check_memory(name: str, nbytes: float, device=None, what: str = "", hint: str | None = None) -> int:
    """Raise before allocating when ``nbytes`` (an estimate of what a request will allocate) is
    more than ``MEMORY_HEADROOM`` of the free memory of ``device``; return it as an int.

    ``name`` is the parameter that sets the size (``resolution``, ``--width``), ``what`` says what
    the memory is for, ``hint`` replaces the closing "choose a smaller ``name``". Where free
    memory cannot be told the request goes ahead."""
    nbytes = int(nbytes)
    free = _available_bytes(device)
    if free is not None and nbytes > MEMORY_HEADROOM * free:
        dev = resolve_device(device)
        label = f" for {what}" if what else ""
        raise WarpwaterError(
            f"{name}: needs about {format_bytes(nbytes)}{label} on {dev.alias}, but only "
            f"{format_bytes(free)} is free; {hint or f'choose a smaller {name}'}")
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


NAME_MAX = 255
"""Longest file name [bytes] where the file system does not say (Linux, macOS, Windows NTFS)."""

TEMP_PREFIX = ".ww-"
"""Temporary files of :func:`atomic_output` are ``.ww-XXXXXXXX.tmp<ext>`` beside the target: a short
hidden name (so a 255-byte target name still fits) that keeps the extension writers choose the
format by (USD, OpenEXR)."""


def _name_max(folder: str) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return NAME_MAX


def _split_missing(folder: str) -> tuple[str, list[str]]:
    """(nearest existing ancestor of ``folder``, the missing folders below it, top first)."""
    missing = []
    cur = folder
    while not os.path.lexists(cur):
        missing.append(cur)
        parent = os.path.dirname(cur)
        if parent == cur:
            break
        cur = parent
    return cur, missing[::-1]


def _reason(exc: BaseException) -> str:
    """A short reason from an OSError: ``No space left on device, ENOSPC``."""
    import errno

    text = getattr(exc, "strerror", None) or " ".join(str(exc).split())[:200] or type(exc).__name__
    code = errno.errorcode.get(getattr(exc, "errno", None) or -1)
    return f"{text}, {code}" if code else text


def check_output_path(name: str, path: str | os.PathLike) -> str:
    """Raise unless a file can be written at ``path``; return the path. Creates nothing.

    Checked: ``path`` is not a folder; the nearest existing folder above it is a folder (not a
    file) in which a file can be created (tried with a temporary file, removed at once: this
    sees read-only mounts, /proc and permissions as the process meets them); every missing
    folder name and the file name fit the file system's name limit. Missing folders are made
    by :func:`atomic_output` when the file is written (and removed again if the write fails).
    """
    path = os.fspath(path)
    if not path:
        raise WarpwaterError(f"{name} is empty; give a file path")
    if os.path.isdir(path) or path.endswith(("/", os.sep)):
        raise WarpwaterError(f"{name} {path!r} is a folder; give a file path")
    full = os.path.abspath(path)
    folder = os.path.dirname(full)
    existing, missing = _split_missing(folder)
    if not os.path.isdir(existing):
        why = f"{missing[0]!r}: {existing!r} is a file, not a folder" if missing else \
            f"{existing!r}: a file of that name exists"
        raise WarpwaterError(f"{name} {path!r}: cannot create folder {why}")
    limit = _name_max(existing)
    for part in [os.path.basename(m) for m in missing] + [os.path.basename(full)]:
        size = len(os.fsencode(part))
        if size > limit:
            raise WarpwaterError(f"{name}: the name {part[:24]!r}... is {size} bytes; the file system allows "
                                 f"{limit} (give a shorter file or folder name)")
    probe = None
    try:
        probe = _new_temp_file(existing, "")
    except OSError as exc:
        what = f"cannot create folder {missing[0]!r}" if missing else f"cannot create files in {existing!r}"
        raise WarpwaterError(f"{name} {path!r}: {what} ({_reason(exc)})") from None
    finally:
        _cleanup(probe, [])
    return path


def _new_temp_file(folder: str, ext: str, hold: list | None = None) -> str:
    """Create an empty, new hidden file ``TEMP_PREFIX + random + .tmp + ext`` in ``folder`` (mode
    0666 less the umask, as a normally created file) and return its path. The name is put in
    ``hold[0]`` before the file exists, so a signal at any point leaves no file the caller cannot
    name for its clean-up."""
    hold = [None] if hold is None else hold
    while True:
        hold[0] = os.path.join(folder, f"{TEMP_PREFIX}{secrets.token_hex(4)}.tmp{ext}")
        try:
            os.close(os.open(hold[0], os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return hold[0]
        except FileExistsError:
            continue


def _make_folders(folder: str) -> list[str]:
    """Create ``folder`` and its missing parents; return the ones created (top first)."""
    _, missing = _split_missing(folder)
    created = []
    try:
        for m in missing:
            try:
                os.mkdir(m)
            except FileExistsError:
                if os.path.isdir(m):  # made meanwhile by another writer: not ours to remove
                    continue
                raise
            created.append(m)
    except BaseException:
        _remove_folders(created)
        raise
    return created


def _remove_folders(created: list[str]) -> None:
    """Remove the folders :func:`_make_folders` created, deepest first, while they are empty."""
    for m in reversed(created):
        try:
            os.rmdir(m)
        except OSError:
            return


def _disk_full(folder: str) -> bool:
    """Whether the file system holding ``folder`` has (almost) no space left for this process."""
    try:
        st = os.statvfs(folder)
    except (OSError, AttributeError):
        return False
    return st.f_bavail * st.f_frsize < 1 << 16 or (st.f_files > 0 and st.f_favail == 0)


@contextmanager
def atomic_output(path: str | os.PathLike, name: str = "output path"):
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    The file at ``path`` is either the complete new file or untouched. On any exception,
    KeyboardInterrupt and the ``warpwater`` command's SIGTERM exception included, the temporary
    file and the folders made for it are removed. An OSError while making the folders, writing or
    renaming (disk full, quota, read-only file system, permissions, a name too long) becomes one
    short :class:`WarpwaterError` naming ``name``, the path and the reason; so does any other
    error of the writer when the file system is then full (writers such as USD report a full
    disk in their own, long words). Other errors propagate as they are.
    """
    path = check_output_path(name, path)
    full = os.path.abspath(path)
    folder = os.path.dirname(full)
    ext = os.path.splitext(full)[1]
    if len(os.fsencode(TEMP_PREFIX + "XXXXXXXX.tmp" + ext)) > _name_max(_split_missing(folder)[0]):
        ext = ""  # an absurdly long extension: the writer then needs no extension to pick the format
    existed = os.path.exists(full)
    created: list[str] = []
    tmp = None

    def failed(exc) -> WarpwaterError:
        kept = "left unchanged" if existed else "not written"
        return WarpwaterError(f"{name} {path!r}: cannot write ({exc}); the file was {kept}")

    try:
        created = _make_folders(folder)
        hold = [None]
        try:
            tmp = _new_temp_file(folder, ext, hold)
        finally:
            tmp = hold[0]  # named even when a signal interrupts the creation
        yield tmp
        os.replace(tmp, full)
        tmp = None
    except OSError as exc:
        reason = _reason(exc)
        other = getattr(exc, "filename", None)
        if isinstance(other, str) and os.path.abspath(other) not in (full, os.path.abspath(tmp or full)):
            reason += f" at {other!r}"  # a folder it had to make, or a file the writer touched
        _cleanup(tmp, created)
        raise failed(reason) from None
    except Exception as exc:
        full_disk = _disk_full(folder)  # before the temporary file is removed and frees its space
        _cleanup(tmp, created)
        if full_disk:  # the writer's own words (USD: C++ locations, the layer) say no more than this
            raise failed(f"no space left on device; the writer stopped with {type(exc).__name__}") from None
        raise
    except BaseException:
        _cleanup(tmp, created)
        raise


def _cleanup(tmp: str | None, created: list[str]) -> None:
    if tmp is not None:
        try:
            os.remove(tmp)
        except OSError:
            pass
    _remove_folders(created)


def write_atomic(path: str | os.PathLike, writer: Callable[[str], None], name: str = "output path") -> str:
    """Call ``writer(tmp_path)`` and move the result onto ``path`` atomically; return ``path``
    (see :func:`atomic_output` for what is guaranteed on failure)."""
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
