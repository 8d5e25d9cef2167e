"""A Ray session for the commands that run tasks on Ray: ``warpwater render --workers K`` (frames,
:mod:`warpwater.render.distributed`) and ``warpwater simulate --workers K`` (value-clip chunks,
:mod:`warpwater.scene_parallel`).

Ray is optional: it is imported here only, and only when one of those commands asks for more than
one worker or for ``--ray-address``. What is shared:

* :func:`check_ray`: the ``ray`` module, or one error saying how to install it;
* :func:`check_address`: a TCP check of ``--ray-address`` within :data:`CONNECT_TIMEOUT_S`, so an
  address where nothing answers is one clear error instead of a hang in ``ray.init``;
* :func:`start`: a local Ray with ``num_cpus=K`` (or the cluster at the address); a session the
  process already has (``ray.init`` in a notebook or a test) is used and left running;
* :func:`run_tasks`: waits for task refs with SIGINT / SIGTERM deferred around Ray's C++ wait
  (:func:`signals_deferred`), maps a failed task to one error (:func:`task_failure`) and cancels
  the tasks left on any error or interrupt.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import socket
import sys
import threading
import time
from contextlib import contextmanager

from .core import WarpwaterError, _reason

CONNECT_TIMEOUT_S = 5.0
"""Seconds to wait for the TCP port of ``--ray-address`` to answer."""

MAX_RETRIES = 3
"""Times Ray runs a task again after its worker process died (killed, out of memory)."""

INSTALL_HINT = 'pip install "warpwater[distributed]" (or pip install "ray>=2.9")'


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


def worker_threads(workers: int, address: str | None, gpu: bool) -> int | None:
    """CPU threads of one worker (banded CPU kernels; on a GPU its host work: PNG deflate, USD):
    cores // K for a local session, 1 on a cluster's CPU workers (whose cores Ray counts), the
    default on a cluster's GPU workers."""
    if address is not None:
        return None if gpu else 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, cores // workers)


def gpus_per_task(ray, workers: int, flag: str = "--device cuda") -> float:
    """``num_gpus`` of each task of a K-worker GPU job on a session with G GPUs: 1 where G >= K (a
    GPU each), else 1 / ceil(K / G) floored to Ray's 1e-4 resource unit, so that ceil(K / G) tasks
    share a GPU and the K workers run at once. Refuses a session without a GPU."""
    total = float(ray.cluster_resources().get("GPU", 0.0))
    if total < 1.0:
        raise WarpwaterError(f"{flag}: the Ray session has no GPU (ray.cluster_resources() lists {total:g}); "
                             "use --device cpu or a cluster with GPUs")
    per_gpu = math.ceil(workers / math.floor(total))
    return 1.0 if per_gpu <= 1 else math.floor(10000.0 / per_gpu) / 10000.0


def start(ray, workers: int, address: str | None, quiet: bool, command: str = "render") -> bool:
    """Connect to Ray (``address`` already passed :func:`check_address`); returns whether this call
    started the session (and must stop it)."""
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
        print(f"warpwater {command}: note: Ray {where} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return True


def task_failure(ray, exc: BaseException, what: str, after_deaths: str) -> BaseException:
    """The error to raise for the failed task of ``what`` (e.g. "frame 3"): its own
    WarpwaterError, or a RuntimeError saying its worker died ``MAX_RETRIES + 1`` times (then
    ``after_deaths`` says what is kept), or what it raised."""
    cause = getattr(exc, "cause", None)
    if isinstance(cause, WarpwaterError):
        return WarpwaterError(str(cause))
    if isinstance(exc, ray.exceptions.WorkerCrashedError) or "died" in str(exc).lower():
        return RuntimeError(f"{what}: its Ray worker died on each of {MAX_RETRIES + 1} tries; {after_deaths}")
    return RuntimeError(f"{what}: {type(cause or exc).__name__}: {cause or exc}")


@contextmanager
def signals_deferred():
    """Hold SIGINT / SIGTERM during the block, then deliver one that came to the handler that was
    in place (KeyboardInterrupt, the ``warpwater`` command's Terminated) from Python code."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list = []
    sigs = [s for s in (signal.SIGINT, signal.SIGTERM) if signal.getsignal(s) is not signal.SIG_IGN]  # ignored stays so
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


def run_tasks(ray, labels: dict, on_result, failure) -> None:
    """Wait for every ref of ``labels`` (ref -> label), calling ``on_result(label, value)`` as each
    finishes (in finishing order); a failed task raises ``failure(exc, label)``. On any error or
    interrupt the tasks left are cancelled (a running one is interrupted, so its atomic write
    cleans up) and waited for up to 10 s before the exception propagates."""
    remaining = list(labels)
    try:
        while remaining:
            with signals_deferred():  # a handler raising inside Ray's C++ wait is garbled
                done, remaining = ray.wait(remaining, num_returns=len(remaining), timeout=0.25)
            for ref in done:
                try:
                    value = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    raise failure(exc, labels[ref]) from None
                on_result(labels[ref], value)
    except BaseException:
        for ref in remaining:
            ray.cancel(ref)
        if remaining:
            ray.wait(remaining, num_returns=len(remaining), timeout=10.0)
        raise
