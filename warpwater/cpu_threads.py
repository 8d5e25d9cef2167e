"""Every core on the CPU: one kernel launch split into bands along one axis, run from a thread pool.

Warp runs a CPU kernel on the thread that launches it, one element after another, and releases
the GIL while the kernel runs: two Python threads each launching half of a 200k-element
kernel finish 1.99x sooner than one launch of it (Warp 1.20.1, this 2-core machine). So
:func:`launch` splits a CPU launch of ``dim`` into ``n`` bands of the axis ``axis``, band b
covering indices [s_b, s_b + len_b), and launches them at once from a pool of ``n - 1``
threads plus the caller. A banded kernel takes ``band_start: int`` as its **last parameter** (after the outputs) and
adds it to its ``axis`` index (``i, j = wp.tid(); i += band_start``); launched whole (CUDA, one
thread, or a small launch) it gets ``band_start = 0``.

Results are those of the one-thread launch, bit for bit, when every element is computed
independently of the others (no atomics, no reads of what another element writes): the
same compiled code runs the same arithmetic per element, only on another thread. Kernels with
atomics are not banded, not even an order-free max: Warp's CPU atomics are plain
read-modify-writes (the CPU backend runs a launch on one thread), so two bands adding into, or
taking the max of, one value can lose an update. Where a banded kernel has an atomic path it is
the CUDA one; on the CPU each element writes its own slot and one thread reduces them.

Threads: ``WARPWATER_CPU_THREADS`` (an integer >= 1) if set, else the cores this process may
run on (``os.sched_getaffinity``); :func:`set_cpu_threads` changes it in a running process.
A launch is split only where each band gets at least ``MIN_BAND_ELEMENTS`` elements (a band's
launch costs ~20 us of Python).
"""

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import warp as wp

from .core import WarpwaterError

MIN_BAND_ELEMENTS = 4096
"""Fewest elements per band: smaller launches run whole on the calling thread."""

_lock = threading.Lock()
_state = {"threads": None, "pool": None, "pool_size": 0}
_warm: set = set()


def _default_threads() -> int:
    env = os.environ.get("WARPWATER_CPU_THREADS")
    if env is not None and env.strip():
        try:
            n = int(env)
        except ValueError:
            n = 0
        if n < 1 or n > 1024:
            raise WarpwaterError(f"WARPWATER_CPU_THREADS must be an integer in [1, 1024], got {env!r}")
        return n
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def cpu_threads() -> int:
    """Threads a banded CPU launch uses (module docstring)."""
    if _state["threads"] is None:
        _state["threads"] = _default_threads()
    return _state["threads"]


def set_cpu_threads(n: int | None) -> int:
    """Use ``n`` threads (1 = Warp's own single-thread launches; None = the default again).
    Returns the number now in use."""
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1 or n > 1024):
        raise WarpwaterError(f"cpu threads must be an integer in [1, 1024], got {n!r}")
    with _lock:
        _state["threads"] = n
    return cpu_threads()


def _pool(workers: int) -> ThreadPoolExecutor:
    with _lock:
        if _state["pool"] is None or _state["pool_size"] < workers:
            old = _state["pool"]
            _state["pool"] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="warpwater-cpu")
            _state["pool_size"] = workers
            if old is not None:
                old.shutdown(wait=False)
        return _state["pool"]


def map_threads(fn, items, threads: int | None = None) -> list:
    """[fn(x) for x in items], run on up to ``threads`` (default :func:`cpu_threads`) pool threads:
    for host work that releases the GIL (zlib, file writes); results in the order of ``items``."""
    items = list(items)
    n = min(len(items), threads or cpu_threads())
    if n <= 1:
        return [fn(x) for x in items]
    return list(_pool(n).map(fn, items))


def bands(count: int, threads: int, inner: int = 1) -> list[tuple[int, int]]:
    """(start, length) of the bands a launch of ``count`` indices along the banded axis (each
    ``inner`` elements) is split into: as many as ``threads``, each >= MIN_BAND_ELEMENTS elements,
    lengths differing by at most one."""
    n = max(1, min(threads, count, (count * max(inner, 1)) // MIN_BAND_ELEMENTS))
    q, r = divmod(count, n)
    out, s = [], 0
    for b in range(n):
        ln = q + (1 if b < r else 0)
        out.append((s, ln))
        s += ln
    return out


def launch(kernel, dim, inputs, outputs=(), device=None, axis: int = 0, threads: int | None = None,
           element_cost: int = 1) -> None:
    """``wp.launch(kernel, dim, inputs + outputs + [band_start], device)``, split into bands of
    ``axis`` across the CPU's threads (module docstring); a single launch on CUDA.
    ``element_cost``: the work of one element in units of a simple element (e.g. rows x N for a
    thread that transforms whole rows), for the MIN_BAND_ELEMENTS rule."""
    device = wp.get_device(device)
    dims = (int(dim),) if isinstance(dim, int) else tuple(int(x) for x in dim)
    args = list(inputs) + list(outputs)
    n = cpu_threads() if threads is None else threads
    if not device.is_cpu or n <= 1 or device.is_capturing:  # a CPU graph capture records one launch
        wp.launch(kernel, dims, inputs=args + [0], device=device)
        return
    inner = max(1, int(element_cost))
    for k, x in enumerate(dims):
        if k != axis:
            inner *= x
    parts = bands(dims[axis], n, inner)
    if len(parts) == 1:
        wp.launch(kernel, dims, inputs=args + [0], device=device)
        return

    def run(part):
        s, ln = part
        d = list(dims)
        d[axis] = ln
        wp.launch(kernel, tuple(d), inputs=args + [s], device=device)

    key = (id(kernel), str(device))
    if key not in _warm:  # the first launch loads (maybe compiles) the module: not from two threads at once
        run(parts[0])
        _warm.add(key)
        parts = parts[1:]
        if not parts:
            return
    pool = _pool(len(parts) - 1) if len(parts) > 1 else None
    futures = [pool.submit(run, p) for p in parts[1:]] if pool is not None else []
    try:
        run(parts[0])
    finally:
        for f in futures:
            f.result()
