"""Frame-parallel ``warpwater render`` on Ray: ``--workers K`` and ``--ray-address ADDR``.

Imported only for ``--workers`` > 1 or ``--ray-address`` (``import warpwater`` and ``warpwater
--help`` never import Ray). Frame k of a render is a pure function of (scene, t_k, options) for
every option but ``--caustics raytrace`` (refused by :func:`warpwater.render.cli.check_workers`),
so the frames are independent Ray tasks, one per frame:

* **Session**: without ``--ray-address`` a local Ray is started with ``num_cpus=K`` and stopped
  when the job ends, fails, or is interrupted (Ctrl-C, SIGTERM); a session this process already
  has (``ray.init`` in a notebook or a test) is used and left running. ``--ray-address`` joins a
  cluster after a TCP check of the head's port (:data:`CONNECT_TIMEOUT_S`), so an address where
  nothing answers is one clear error instead of a hang.
* **Workers**: each task reserves one CPU (``--device cpu``) or one GPU (``--device cuda``:
  ``num_gpus=1``; Ray sets CUDA_VISIBLE_DEVICES, and the task renders on its ``cuda:0``). A worker
  process builds the :class:`~warpwater.render.scene_adapter.SceneRenderer` of the job on its first
  frame and keeps it for the next ones (:data:`_RENDERERS`). A local CPU worker runs its banded
  kernels on cores // K threads (:mod:`warpwater.cpu_threads`), a cluster's on one.
* **Frames**: the task calls the serial loop's own :func:`~warpwater.render.cli.render_frame`, so
  a frame is bit for bit the serial one on the same device type; it is written atomically
  (:func:`warpwater.core.atomic_output`), so a killed worker leaves no partial image, and Ray runs
  a task whose worker died again (:data:`MAX_RETRIES`).
* **Progress**: one tqdm bar over all frames (the kept ones of ``--resume`` counted as done).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import signal
import socket
import sys
import threading
import time
from contextlib import contextmanager

from ..core import WarpwaterError, _reason

MAX_RETRIES = 3
"""Times Ray runs a frame's task again after its worker process died (killed, out of memory)."""

CONNECT_TIMEOUT_S = 5.0
"""Seconds to wait for the TCP port of ``--ray-address`` to answer."""

KILL_ENV = "WARPWATER_TEST_KILL_FRAME"
"""Test hook: the path of a file holding a frame index k. The worker that is about to render
frame k removes the file and exits at once (``os._exit``), as a killed worker would; the
retried task finds no file and renders the frame (tests/render/test_render_workers.py)."""

INSTALL_HINT = 'pip install "warpwater[distributed]" (or pip install "ray>=2.9")'

_RENDERERS: dict = {}
"""Per worker process: {job key: (renderer, notes)} of the job it renders (one at a time)."""


def check_ray(flag: str = "--workers K > 1"):
    """The ``ray`` module; raises WarpwaterError naming ``flag`` and saying how to install Ray when
    it is missing."""
    try:
        import ray
    except ImportError:
        raise WarpwaterError(f"{flag} needs Ray, which is not installed: {INSTALL_HINT}") from None
    return ray


def check_address(address: str) -> None:
    """Raise WarpwaterError unless ``address`` (host:port, ray://host:port or auto) answers on TCP
    within :data:`CONNECT_TIMEOUT_S`."""
    address = str(address).strip()
    if address == "auto":
        return
    bare = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = bare.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise WarpwaterError(f"--ray-address {address!r} is not host:port (port 1..65535), ray://host:port or auto")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        why = "timed out" if isinstance(exc, socket.timeout) else _reason(exc)
        raise WarpwaterError(f"--ray-address {address!r}: nothing answers at {host}:{port} within "
                             f"{CONNECT_TIMEOUT_S:g} s ({why}); start the cluster (ray start --head) or leave "
                             f"--ray-address out for a local one") from None


def job_key(scene: str, o: dict) -> str:
    """A short hash of the job (scene path, its modification time and size, options): a worker's
    cached renderer is reused only for the same job."""
    st = os.stat(scene)
    text = json.dumps([os.path.abspath(scene), st.st_mtime_ns, st.st_size, o], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _die_if_asked(k: int, flag: str | None) -> None:
    """The :data:`KILL_ENV` hook: exit this worker process at once if ``flag`` names frame ``k``."""
    if not flag:
        return
    try:
        with open(flag, encoding="utf-8") as f:
            target = int(f.read().strip())
    except (OSError, ValueError):
        return
    if target != k:
        return
    try:
        os.remove(flag)
    except FileNotFoundError:
        return  # another worker took it
    os._exit(1)


def _render_task(scene: str, o: dict, key: str, k: int, target: str, threads: int | None, flag: str | None):
    """Ray task: render frame ``k`` of the job to ``target``; returns (k, fps, renderer notes)."""
    from .cli import build_renderer, frame_fps, render_frame

    got = _RENDERERS.get(key)
    if got is None:
        _RENDERERS.clear()
        device = None
        if o["device_type"] == "cuda":
            device = "cuda:0"  # the one GPU Ray gave this task (CUDA_VISIBLE_DEVICES)
        elif threads:
            from ..cpu_threads import set_cpu_threads

            set_cpu_threads(threads)
        got = _RENDERERS[key] = build_renderer(scene, o, device)
    renderer, notes = got
    _die_if_asked(k, flag)
    render_frame(renderer, o, k, target)
    return k, frame_fps(renderer, o), notes


def _start(ray, workers: int, address: str | None, quiet: bool) -> bool:
    """Connect to Ray; returns whether this call started the session (and must stop it)."""
    if address is not None:
        check_address(address)
    if ray.is_initialized():
        return False
    t0 = time.perf_counter()
    kwargs = {"address": address} if address is not None else {"num_cpus": workers}
    on_term = signal.getsignal(signal.SIGTERM)
    try:
        ray.init(include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"--ray-address {address!r}" if address is not None else "--workers (local Ray)"
        raise WarpwaterError(f"{where}: Ray did not start ({' '.join(str(exc).split())[:300]})") from None
    except BaseException:  # interrupted while starting: stop what did start
        if ray.is_initialized():
            ray.shutdown()
        raise
    finally:
        if on_term is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, on_term)  # Ray's own handler exits at once; ours unwinds (cleans up)
    if not quiet:
        where = f"joined {address}" if address is not None else f"started locally ({workers} CPUs)"
        print(f"warpwater render: note: Ray {where} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return True


def _failure(ray, exc: BaseException, k: int) -> BaseException:
    """The error to raise for frame ``k``'s failed task."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, WarpwaterError):
        return WarpwaterError(str(cause))
    if isinstance(exc, ray.exceptions.WorkerCrashedError) or "died" in str(exc).lower():
        return RuntimeError(f"frame {k}: its Ray worker died on each of {MAX_RETRIES + 1} tries; the frames written are kept "
                            f"(run again with --resume to render the others)")
    return RuntimeError(f"frame {k}: {type(cause or exc).__name__}: {cause or exc}")


@contextmanager
def _signals_deferred():
    """Hold SIGINT / SIGTERM during the block, then deliver one that came to the handler that was
    in place (KeyboardInterrupt, the ``warpwater`` command's Terminated) from Python code."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: caught.append(signum)) for s in sigs}
    try:
        yield caught
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if caught:
        handler = previous[caught[0]]
        if callable(handler):
            handler(caught[0], None)
        if caught[0] == signal.SIGINT:
            raise KeyboardInterrupt
        raise SystemExit(128 + caught[0])


def render_on_ray(scene: str, o: dict, targets: list[str], pending: list[int], workers: int,
                  address: str | None = None, quiet: bool = False, name: str = "frames") -> float | None:
    """Render frames ``pending`` of ``targets`` on Ray (module docstring); returns the fps of the
    job (None if nothing was rendered). On any error or interrupt the tasks left are cancelled
    and a session started here is shut down before the exception propagates."""
    ray = check_ray()
    if not pending:
        return None
    started = _start(ray, workers, address, quiet)
    from tqdm import tqdm

    bar = tqdm(total=len(targets), initial=len(targets) - len(pending), unit="frame", leave=False,
               desc=f"render {name} ({workers} workers)", disable=quiet)
    remaining: list = []
    try:
        gpu = o["device_type"] == "cuda"
        task = ray.remote(max_retries=MAX_RETRIES, retry_exceptions=False)(_render_task).options(
            num_cpus=1, num_gpus=1 if gpu else 0)
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        threads = None if gpu else (max(1, cores // workers) if address is None else 1)
        key, flag = job_key(scene, o), os.environ.get(KILL_ENV)
        frame_of = {task.remote(scene, o, key, k, targets[k], threads, flag): k for k in pending}
        remaining = list(frame_of)
        fps, noted = None, quiet
        while remaining:
            with _signals_deferred():  # a handler raising inside Ray's C++ wait is garbled
                done, remaining = ray.wait(remaining, num_returns=len(remaining), timeout=0.25)
            for ref in done:
                try:
                    _, fps, notes = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    raise _failure(ray, exc, frame_of[ref]) from None
                if not noted:
                    for note in notes:
                        print(f"warpwater render: note: {note}", file=sys.stderr)
                    noted = True
                bar.update(1)
        return fps
    except BaseException:
        for ref in remaining:  # a plain cancel interrupts a running frame: its atomic write cleans up
            ray.cancel(ref)
        if remaining:
            ray.wait(remaining, num_returns=len(remaining), timeout=10.0)
        raise
    finally:
        bar.close()
        if started:
            ray.shutdown()
