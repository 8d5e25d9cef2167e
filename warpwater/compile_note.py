"""A one-line note on stderr while Warp compiles warpwater's kernels (a cold kernel cache).

Warp compiles each kernel module on its first use and caches the binary (``~/.cache/warp`` or
``$WARP_CACHE_PATH``); a first run on a new machine therefore spends some seconds compiling,
with Warp's own per-module lines turned off by the command-line tool. :func:`enable` prints

    warpwater: compiling Warp kernels for the CPU (first run only: cached in DIR)

once per process, just before the first warpwater module is compiled, and nothing when every
module is loaded from the cache or when the module compiled is not warpwater's (a script's own
kernels). ``warpwater.core`` enables it on import, so the command line and the Python API both
say it; ``WARPWATER_COMPILE_NOTE=0`` turns it off.

Hook: Warp 1.20's ``Module._run_codegen`` (warp/_src/context.py), which ``Module._compile`` calls
only after its cache lookup missed (from any thread: the note is printed once under a lock).
With a Warp that lacks it, :func:`enable` returns False and nothing is printed.
"""

import functools
import os
import sys
import threading

ENV = "WARPWATER_COMPILE_NOTE"
"""Environment variable: ``0`` keeps :func:`enable` from turning the note on."""

_lock = threading.Lock()
_state = {"enabled": False, "printed": False, "original": None, "stream": None}


def _is_warpwater(module) -> bool:
    """Whether a Warp module holds a warpwater kernel (named ``warpwater.*``, or a kernel made by a
    warpwater factory, whose module Warp names after the function)."""
    if str(getattr(module, "name", "")).startswith("warpwater."):
        return True
    for kernel in list(getattr(module, "kernels", {}).values()):
        if str(getattr(getattr(kernel, "func", None), "__module__", "")).startswith("warpwater."):
            return True
    return False


def _note(module, is_cpu: bool) -> None:
    with _lock:
        if not _state["enabled"] or _state["printed"] or not _is_warpwater(module):
            return
        _state["printed"] = True
    import warp as wp

    where = "the CPU" if is_cpu else "the GPU"
    stream = _state["stream"] or sys.stderr
    print(f"warpwater: compiling Warp kernels for {where} (first run only: cached in {wp.config.kernel_cache_dir})",
          file=stream, flush=True)


def enable(stream=None) -> bool:
    """Print the compile note (module docstring) once in this process, to ``stream`` (default
    stderr at the time of printing). Returns whether Warp's compile step was hooked (False
    with ``WARPWATER_COMPILE_NOTE=0``)."""
    if os.environ.get(ENV, "").strip() == "0":
        return False
    try:
        from warp._src import context
    except ImportError:  # another Warp layout: no note, nothing else changes
        return False

    module_cls = getattr(context, "Module", None)
    original = _state["original"] or getattr(module_cls, "_run_codegen", None)
    if original is None:
        return False
    if _state["original"] is None:
        @functools.wraps(original)
        def _run_codegen(self, options, is_cpu, *args, **kwargs):
            _note(self, bool(is_cpu))
            return original(self, options, is_cpu, *args, **kwargs)

        _state["original"] = original
        module_cls._run_codegen = _run_codegen
    _state["enabled"], _state["stream"] = True, stream
    return True


def disable() -> None:
    """Stop printing the note and restore Warp's compile step."""
    from warp._src import context

    if _state["original"] is not None:
        context.Module._run_codegen = _state["original"]
    _state.update(enabled=False, original=None, stream=None)


def printed() -> bool:
    """Whether the note was printed in this process."""
    return _state["printed"]
