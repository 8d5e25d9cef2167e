"""A one-line note on stderr while Warp compiles kernels (a cold kernel cache).

Warp compiles each kernel module on its first use and caches the binary (``~/.cache/warp`` or
``$WARP_CACHE_PATH``); a first ``warpwater`` run on a new machine therefore spends about a minute
compiling on a CPU, with Warp's own per-module lines turned off by the CLI. :func:`enable` prints

    warpwater: compiling Warp kernels for the CPU (about a minute on a first run; cached for later runs in DIR)

once per process, just before the first module is compiled, and nothing when every module is
loaded from the cache. The command-line tool enables it; a script may call it too.

Hook: Warp 1.20's ``Module._run_codegen`` (warp/_src/context.py), which ``Module._compile`` calls
only after its cache lookup missed. With a Warp that lacks it, :func:`enable` returns False and
nothing is printed.
"""

import functools
import sys
import threading

_lock = threading.Lock()
_state = {"enabled": False, "printed": False, "original": None, "stream": None}


def _note(is_cpu: bool) -> None:
    with _lock:
        if not _state["enabled"] or _state["printed"]:
            return
        _state["printed"] = True
    import warp as wp

    where = "the CPU" if is_cpu else "the GPU"
    stream = _state["stream"] or sys.stderr
    print(f"warpwater: compiling Warp kernels for {where} (about a minute on a first run; cached for later "
          f"runs in {wp.config.kernel_cache_dir})", file=stream, flush=True)


def enable(stream=None) -> bool:
    """Print the compile note (module docstring) once in this process, to ``stream`` (default
    stderr at the time of printing). Returns whether Warp's compile step could be hooked."""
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
            _note(bool(is_cpu))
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
