"""Frame-parallel ``warpwater render`` on Ray: ``--workers K`` and ``--ray-address ADDR``.

Imported only for ``--workers`` > 1 or ``--ray-address`` (``import warpwater`` and ``warpwater
--help`` never import Ray). Frame k of a render is a pure function of (scene, t_k, options) for
every option but ``--caustics raytrace`` (refused by :func:`warpwater.render.cli.check_workers`),
so the frames are independent Ray tasks, one per frame:

* **Session** (:mod:`warpwater.ray_session`, shared with ``warpwater simulate --workers``): without ``--ray-address`` a local Ray is started with ``num_cpus=K`` and stopped
  when the job ends, fails, or is interrupted (Ctrl-C, SIGTERM); a session this process already
  has (``ray.init`` in a notebook or a test) is used and left running. ``--ray-address`` joins a
  cluster after a TCP check of the head's port (:data:`CONNECT_TIMEOUT_S`), so an address where
  nothing answers is one clear error instead of a hang.
* **Workers**: each task reserves one CPU (``--device cpu``) or a GPU (``--device cuda``: a whole
  one where the session has a GPU per worker, else ``num_gpus`` = 1 / ceil(K / G), so that the K
  workers share the G GPUs (:func:`~warpwater.ray_session.gpus_per_task`); Ray sets
  CUDA_VISIBLE_DEVICES, and the task renders on its ``cuda:0``). A worker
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
import os
import sys

from ..ray_session import (  # the shared session pieces (warpwater.ray_session)
    CONNECT_TIMEOUT_S,
    INSTALL_HINT,
    MAX_RETRIES,
    check_address,
    check_ray,
    gpus_per_task,
    run_tasks,
    start,
    task_failure,
    worker_threads,
)

KILL_ENV = "WARPWATER_TEST_KILL_FRAME"
"""Test hook: the path of a file holding a frame index k. The worker that is about to render
frame k removes the file and exits at once (``os._exit``), as a killed worker would; the
retried task finds no file and renders the frame (tests/render/test_render_workers.py)."""

__all__ = ["CONNECT_TIMEOUT_S", "INSTALL_HINT", "KILL_ENV", "MAX_RETRIES", "check_address", "check_ray", "job_key",
           "render_on_ray"]

_RENDERERS: dict = {}
"""Per worker process: {job key: (renderer, notes, FrameClock)} of the job it renders (one at a time)."""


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
    from .cli import build_renderer, frame_clock, frame_fps, render_frame

    got = _RENDERERS.get(key)
    if got is None:
        _RENDERERS.clear()
        device = "cuda:0" if o["device_type"] == "cuda" else None  # the GPU Ray gave it (CUDA_VISIBLE_DEVICES)
        if threads:
            from ..cpu_threads import set_cpu_threads

            set_cpu_threads(threads)
        renderer, notes = build_renderer(scene, o, device)
        got = _RENDERERS[key] = (renderer, notes, frame_clock(renderer, o, True, "--workers"))
    renderer, notes, clock = got
    _die_if_asked(k, flag)
    clock.prepare(k)  # the frames before k that the water's state needs (render/frame_history.py)
    render_frame(renderer, o, k, target)
    clock.done(k)
    return k, frame_fps(renderer, o), notes


def _check_gpu_share(o: dict, workers: int, gpus: float) -> None:
    """Refuse K workers sharing this machine's GPUs when their frame buffers do not fit together
    (each worker holds a whole frame: 4 workers at 3840 x 2160, --supersample 2 ran an H100 out of
    memory)."""
    import math

    import warp as wp

    from ..core import WarpwaterError
    from .frame_memory import workers_per_gpu

    if not wp.is_cuda_available():
        return
    total = wp.get_device("cuda:0").total_memory
    fit, need = workers_per_gpu(o, total)
    per_gpu = math.ceil(workers / max(1, math.floor(gpus)))
    if per_gpu > fit:
        raise WarpwaterError(
            f"--workers {workers}: {per_gpu} workers would share each GPU, but one {o['width']} x {o['height']} frame at "
            f"--supersample {o['supersample']} takes {need / 2**30:.1f} GiB of the GPU's {total / 2**30:.1f} GiB, so at "
            f"most {fit} fit on one (--workers <= {max(1, fit) * max(1, math.floor(gpus))}, or a smaller --supersample)")


def render_on_ray(scene: str, o: dict, targets: list[str], pending: list[int], workers: int,
                  address: str | None = None, quiet: bool = False, name: str = "frames") -> float | None:
    """Render frames ``pending`` of ``targets`` on Ray (module docstring); returns the fps of the
    job (None if nothing was rendered). On any error or interrupt the tasks left are cancelled
    and a session started here is shut down before the exception propagates."""
    ray = check_ray()
    if not pending:
        return None
    started = start(ray, workers, address, quiet, "render")
    from tqdm import tqdm

    bar = tqdm(total=len(targets), initial=len(targets) - len(pending), unit="frame", leave=False,
               desc=f"render {name} ({workers} workers)", disable=quiet)
    try:
        gpu = o["device_type"] == "cuda"
        share = gpus_per_task(ray, workers) if gpu else 0
        if gpu and share < 1.0 and address is None:
            _check_gpu_share(o, workers, ray.cluster_resources().get("GPU", 1.0))
        task = ray.remote(max_retries=MAX_RETRIES, retry_exceptions=False)(_render_task).options(
            num_cpus=1, num_gpus=share)
        threads = worker_threads(workers, address, gpu)
        key, flag = job_key(scene, o), os.environ.get(KILL_ENV)
        frame_of = {task.remote(scene, o, key, k, targets[k], threads, flag): k for k in pending}
        got = {"fps": None, "noted": quiet}

        def done(k, value):
            _, got["fps"], notes = value
            if not got["noted"]:
                for note in notes:
                    print(f"warpwater render: note: {note}", file=sys.stderr)
                got["noted"] = True
            bar.update(1)

        def failure(exc, k):
            return task_failure(ray, exc, f"frame {k}", "the frames written are kept (run again with --resume "
                                "to render the others)")

        run_tasks(ray, frame_of, done, failure)
        return got["fps"]
    finally:
        bar.close()
        if started:
            ray.shutdown()
