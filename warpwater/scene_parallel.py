"""Parallel ``warpwater simulate --workers K``: frames meshed on Ray into USD value clips (issue 18,
point 2; docs/scale-out.md, "Parallel simulate").

A water surface whose model is a function of t (sines, Gerstner, spectral and flow oceans, static
meshes, layers of those; foam of the spectral ocean excepted, :func:`stateful_water`) is the same at frame f whichever frames came before, so its frames are
split into contiguous chunks [a_c, a_c+1), each meshed by one Ray task into its own clip layer
(``io/usd_clips.py``: frames a_c .. a_c+1, the next chunk's first included, so USD interpolates
across the boundary as in one layer). What carries state from frame to frame -- floating bodies
(each pose is the last one stepped by 1/fps), water with a dynamic layer (its heights are the
last ones stepped) or with written spectral-ocean foam (it decays from the last frame), and the
meshes a dynamic layer's sources move -- runs in ONE task over all frames, with the
serial loop's own code (:func:`warpwater.scene.frame_loop`), into the clip "state".

Every task runs the serial code on its part of the frames, so every time sample of the stitched
stage is the serial stage's, bit for bit on one device type (tests/io/test_simulate_clips.py). The
workers load the scene themselves from a :class:`SceneSource` (a file and the selection of
``load_scene``; the scene's wave models hold device arrays and USD stages that do not travel).

Ray is imported only here and in :mod:`warpwater.ray_session`, only for ``workers`` > 1 or a
``ray_address``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import shutil
import time
import warnings
from dataclasses import dataclass

from .core import WarpwaterError, check_int, resolve_device

MAX_WORKERS = 1024
MIN_CHUNK = 8
"""Fewest frames of a chunk when the chunk size is chosen (``chunk=None``): each chunk pays one
boundary frame twice and one clip file."""
CHUNKS_PER_WORKER = 3
"""Chunks per worker when the chunk size is chosen: a worker that is slow (a shared core) is
left fewer frames to finish at the end."""

FAIL_ENV = "WARPWATER_TEST_FAIL_CHUNK"
"""Test hook: a chunk index c (read by the driver when the job starts); the task of chunk c raises
instead of writing its clip (a job that fails mid-way must leave no output:
tests/io/test_simulate_clips.py)."""

_SCENES: dict = {}
"""Per worker process: {job key: (scene, surfaces)} of the job it meshes (one at a time)."""


@dataclass(frozen=True)
class SceneSource:
    """What a worker loads: ``load_scene(path, water_prim, body_prims)`` with every grid at
    ``resolution`` (None: as authored)."""

    path: str
    water_prim: str | None = None
    body_prims: tuple | None = None
    resolution: int | None = None

    def load(self):
        from .scene import load_scene, with_overrides

        bodies = None if self.body_prims is None else list(self.body_prims)
        scene = load_scene(self.path, water_prim=self.water_prim, body_prims=bodies)
        return with_overrides(scene, resolution=self.resolution)


def plan_chunks(frames: int, workers: int, chunk: int | None = None) -> list[tuple[int, int]]:
    """Contiguous chunks [a, b) covering frames 0..frames-1: ``chunk`` frames each (the last may be
    shorter), or when None max(MIN_CHUNK, ceil(frames / (CHUNKS_PER_WORKER workers)))."""
    if chunk is None:
        chunk = max(MIN_CHUNK, math.ceil(frames / (CHUNKS_PER_WORKER * workers)))
    return [(a, min(a + chunk, frames)) for a in range(0, frames, chunk)]


def stateful_water(scene, write: tuple[str, ...]) -> list[int]:
    """Indices of the water bodies whose frames depend on the frames before: a dynamic layer (its
    heights are the last ones stepped), or foam written from a model that has foam (the spectral
    ocean's foam is injected where the surface folds and decays from the last update,
    F <- F exp(-|t - t_last| / foam_decay) + injection: a running state, as a dynamic layer's),
    and every water body when a floating body carries a dry volume (its faces' ``warpwater:dry``
    flags follow the bodies' poses, which only the state task has)."""
    from .scene_dynamic import dynamic_layer

    dry = any(getattr(b, "dry_volume", None) is not None for b in scene.bodies)

    def stateful(w):
        return dry or dynamic_layer(w.model)[0] is not None or (
            "foam" in write and w.model is not None and w.model.has_foam) \
            or getattr(w, "foam_sim", None) is not None  # a foam field and spray: advected from the frame before

    return [i for i, w in enumerate(scene.water) if stateful(w)]


def _job_key(source: SceneSource, o: dict) -> str:
    st = os.stat(source.path)
    text = json.dumps([os.path.abspath(source.path), st.st_mtime_ns, st.st_size, dataclasses.astuple(source), o],
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _worker_device(o: dict, threads: int | None):
    if threads:
        from .cpu_threads import set_cpu_threads

        set_cpu_threads(threads)
    return "cuda:0" if o["cuda"] else "cpu"  # cuda:0: the GPU Ray gave this task (CUDA_VISIBLE_DEVICES)


def _chunk_task(source: SceneSource, o: dict, key: str, c: int, a: int, b: int, target: str, threads):
    """Ray task: frames a .. min(b, frames - 1) of the pure water bodies into the clip ``target``;
    returns (c, declarations, seconds (loading the scene and building the surfaces, the first
    chunk of a job in a worker only; meshing and authoring the frames; writing the clip; CPU
    seconds of the process, all its threads, meshing and authoring))."""
    from .io import StageWriter
    from .io.usd_clips import export_layer, time_sample_layer
    from .scene import add_water_prims, frame_loop

    device = _worker_device(o, threads)
    t0 = time.perf_counter()
    got = _SCENES.get(key)
    if got is None:
        _SCENES.clear()
        scene = source.load()
        got = _SCENES[key] = (scene, {})
    scene, built = got
    if o.get("fail") == str(c):
        raise RuntimeError(f"{FAIL_ENV}: chunk {c} fails (test hook)")
    writer = StageWriter(target, fps=o["fps"])
    built.update(add_water_prims(scene, writer, o["write"], device, indices=set(o["pure"]), built=built))
    surfaces = {i: built[i] for i in o["pure"]}
    t1, cpu = time.perf_counter(), time.process_time()
    frame_loop(scene, writer, surfaces, range(a, min(b, o["frames"] - 1) + 1), o["frames"], o["fps"], o["start"])
    t2, cpu = time.perf_counter(), time.process_time() - cpu
    layer, decls = time_sample_layer(writer.stage, o["fps"])
    export_layer(layer, target)
    return c, decls, (t1 - t0, t2 - t1, time.perf_counter() - t2, cpu)


def _state_task(source: SceneSource, o: dict, target: str, threads):
    """Ray task: every frame of the bodies and the dynamic water (the serial loop on them) into the
    clip ``target``; returns (declarations, body notes, seconds simulating, seconds writing)."""
    from .io import StageWriter
    from .io.usd_clips import export_layer, time_sample_layer
    from .io.usd_physics import BodyPrimWriter
    from .scene import _body_groups, add_scenery, add_water_prims, body_notes, frame_loop
    from .scene_dynamic import SceneDriver

    device = _worker_device(o, threads)
    scene = source.load()
    t0 = time.perf_counter()
    fps, frames = o["fps"], o["frames"]
    writer = StageWriter(target, fps=fps)
    surfaces = add_water_prims(scene, writer, o["write"], device, indices=set(o["stateful"]))
    add_scenery(scene, writer, fps)  # the prims of the meshes a moving source carries
    authored = _sampled_paths(writer.stage)  # scenery's own animation: the static layer has it
    dynamic = SceneDriver(scene, fps)
    groups = _body_groups(scene, fps, device)
    dynamic.start(groups, o["start"], device, writer.stage)
    from .scene_foam import FoamDriver

    foam = FoamDriver(scene, fps, device, writer.stage, o["write"], groups)  # foam fields and spray (issue 21)
    notes = body_notes(scene, groups)
    body_writer = BodyPrimWriter(writer.stage, scene.bodies, scene.body_solver) if scene.bodies else None
    frame_loop(scene, writer, surfaces, range(frames), frames, fps, o["start"], dynamic, groups, body_writer,
               foam=foam)
    dynamic.finish()
    t1 = time.perf_counter()
    layer, decls = time_sample_layer(writer.stage, fps, exclude=authored)
    export_layer(layer, target)
    return decls, list(notes), t1 - t0, time.perf_counter() - t1


def _sampled_paths(stage) -> set:
    from pxr import Sdf

    layer, out = stage.GetRootLayer(), set()
    layer.Traverse(Sdf.Path.absoluteRootPath,
                   lambda p: out.add(str(p)) if p.IsPropertyPath() and layer.GetNumTimeSamplesForPath(p) else None)
    return out


@dataclass
class ClipTimings:
    """Seconds of one :func:`simulate_parallel` job (for the benchmark and docs/scale-out.md)."""

    setup: float = 0.0
    """Loading the scene and building the static stage in the driver."""
    ray_start: float = 0.0
    tasks: float = 0.0
    """Wall time from the first task submitted to the last result."""
    chunk_load: list = dataclasses.field(default_factory=list)
    """Per chunk: loading the scene and building the surfaces (the first chunk of a worker), or
    the static prims only (its next chunks)."""
    chunk_mesh: list = dataclasses.field(default_factory=list)
    """Per chunk: meshing and authoring its frames in the worker."""
    chunk_write: list = dataclasses.field(default_factory=list)
    """Per chunk: extracting and writing its clip layer."""
    chunk_cpu: list = dataclasses.field(default_factory=list)
    """Per chunk: CPU seconds (all threads of the worker) meshing and authoring."""
    state: tuple | None = None
    """(simulating, writing) of the state task, or None."""
    stitch: float = 0.0
    """Declarations, static layer, manifests, root layer and the final renames."""
    ray_stop: float = 0.0
    chunks: list = dataclasses.field(default_factory=list)


def simulate_parallel(source: SceneSource, out_path, frames: int = 48, fps: float | None = None,
                      start_time: float = 0.0, device=None, progress: bool = True, overwrite: bool = False,
                      write=None, workers: int = 2, ray_address: str | None = None, chunk: int | None = None,
                      timings: ClipTimings | None = None) -> str:
    """:func:`warpwater.scene.simulate` of ``source`` on Ray with ``workers`` CPUs (or GPUs) into
    ``out_path`` and its clip folder (``io/usd_clips.py``; module docstring); the same values at
    every time code as the serial stage. ``chunk``: frames per chunk (None: chosen,
    :func:`plan_chunks`). A Ray session this process already has is used and left running.

    Everything that can be refused is, before any work: ``workers`` in [1, 1024], ``chunk`` in
    [1, MAX_FRAMES], Ray missing (one line with the install hint), ``ray_address`` where nothing
    answers (:data:`warpwater.ray_session.CONNECT_TIMEOUT_S`), a clip folder that is a file or not
    writable, and every check of the serial ``simulate``. The output is all or nothing: the clip
    files go to a hidden staging folder, moved into place with the root layer only when every task
    succeeded (the old output otherwise untouched, the staging folder removed), Ctrl-C included.
    """
    from .io import StageWriter
    from .io.usd_clips import (STATE_NAME, STATE_SET, STATIC_NAME, WATER_SET, check_clip_folder, chunk_name,
                               commit, declare, export_layer, manifest_layer, root_layer, set_layer_time,
                               staging_folder)
    from .io.usd_conventions import USD_EXTENSIONS
    from .io.usd_physics import BodyPrimWriter
    from .ray_session import (MAX_RETRIES, check_address, check_ray, gpus_per_task, run_tasks, start, task_failure,
                              worker_threads)
    from .scene import (MAX_FRAMES, _check_fps, _check_not_source, _check_stage_memory, _check_start_time,
                        _progress, add_scenery, add_water_prims, check_write)
    from .scene_dynamic import SceneDriver

    tm = timings if timings is not None else ClipTimings()
    workers = check_int("workers (--workers)", workers, 1, MAX_WORKERS)
    frames = check_int("frames", frames, 1, MAX_FRAMES)
    write = check_write(write)
    if chunk is not None:
        chunk = check_int("chunk (--chunk)", chunk, 1, MAX_FRAMES)  # more than frames: one chunk
    if ray_address is not None and not str(ray_address).strip():
        raise WarpwaterError("ray_address (--ray-address) is empty; give host:port of the cluster's head "
                             "(or leave it out)")
    ray = check_ray(f"--workers {workers}" if workers > 1 else "--ray-address")
    if ray_address is not None:
        check_address(ray_address)
    out_path = os.fspath(out_path)
    ext = os.path.splitext(out_path)[1].lower()
    if ext not in USD_EXTENSIONS:
        raise WarpwaterError(f"out_path (--out) {out_path!r} must end in one of {', '.join(USD_EXTENSIONS)}, got {ext!r}")
    folder = check_clip_folder(out_path)  # and that out_path can be written
    t0 = time.perf_counter()
    scene = source.load()
    fps = _check_fps(scene, fps)
    start_time = _check_start_time(start_time, frames, fps)
    if not scene.water:
        raise WarpwaterError("scene has no water body to simulate")
    _check_not_source(scene, out_path, overwrite)
    static = StageWriter(out_path, fps=fps)
    SceneDriver(scene, fps)  # refuses a dynamic layer's dt that does not divide 1/fps
    stateful = stateful_water(scene, write)
    pure = [i for i in range(len(scene.water)) if i not in stateful]
    chunks = plan_chunks(frames, workers, chunk) if pure else []
    if not pure and workers > 1:
        warnings.warn(f"every water body carries state from frame to frame (a dynamic layer, a foam field or "
                      f"written spectral foam, or a floating body's dry volume), so one task simulates it all: "
                      f"--workers {workers} gives no speed-up here (the output is still clips)", stacklevel=2)
    tm.chunks = chunks
    if pure:
        longest = max(b - a for a, b in chunks) + 1
        _check_stage_memory(dataclasses.replace(scene, water=[scene.water[i] for i in pure]), longest, write)
    if stateful:
        _check_stage_memory(dataclasses.replace(scene, water=[scene.water[i] for i in stateful]), frames, write)
    cuda = resolve_device(device).is_cuda
    add_water_prims(scene, static, write, resolve_device(device))
    add_scenery(scene, static, fps)
    from .scene_foam import define_spray_prims

    define_spray_prims(scene, static.stage)  # the spray's Points prims; the state clip holds their frames
    if scene.bodies:
        BodyPrimWriter(static.stage, scene.bodies, scene.body_solver)
    has_state = bool(stateful or scene.bodies)
    o = {"fps": fps, "frames": frames, "start": start_time, "write": write, "cuda": cuda, "pure": pure,
         "stateful": stateful, "fail": os.environ.get(FAIL_ENV)}
    tm.setup = time.perf_counter() - t0
    staging = staging_folder(out_path)
    try:
        t0 = time.perf_counter()
        started = start(ray, workers, ray_address, not progress, "simulate")
        tm.ray_start = time.perf_counter() - t0
        decls: list = []
        notes: list = []
        try:
            opts = dict(max_retries=MAX_RETRIES, retry_exceptions=False)
            res = dict(num_cpus=1, num_gpus=gpus_per_task(ray, workers) if cuda else 0)
            threads = worker_threads(workers, ray_address, cuda)
            labels = {}
            t0 = time.perf_counter()
            if has_state:
                state = ray.remote(**opts)(_state_task).options(**res)
                labels[state.remote(source, o, os.path.join(staging, STATE_NAME), threads)] = "state"
            task = ray.remote(**opts)(_chunk_task).options(**res)
            key = _job_key(source, o)
            for c, (a, b) in enumerate(chunks):
                ref = task.remote(source, o, key, c, a, b, os.path.join(staging, chunk_name(c)), threads)
                labels[ref] = c
            tm.chunk_load, tm.chunk_mesh, tm.chunk_write, tm.chunk_cpu = ([0.0] * len(chunks) for _ in range(4))
            bar = _progress(sum(b - a for a, b in chunks) + (frames if has_state else 0),
                            progress, desc=f"simulate {os.path.basename(out_path)} ({workers} workers)")

            def done(label, value):
                if label == "state":
                    got, body, t_sim, t_write = value
                    notes.extend(body)
                    tm.state = (t_sim, t_write)
                    bar.update(frames)
                else:
                    c, got, (tm.chunk_load[c], tm.chunk_mesh[c], tm.chunk_write[c], tm.chunk_cpu[c]) = value
                    bar.update(chunks[c][1] - chunks[c][0])
                decls.append((label, got))

            def failure(exc, label):
                what = "the bodies' and dynamic water's task" if label == "state" else \
                    f"chunk {label} (frames {chunks[label][0]}..{chunks[label][1] - 1})"
                return task_failure(ray, exc, what, "nothing was written")

            try:
                run_tasks(ray, labels, done, failure)
            finally:
                bar.close()
            tm.tasks = time.perf_counter() - t0
        finally:
            if started:
                t0 = time.perf_counter()
                ray.shutdown()
                tm.ray_stop = time.perf_counter() - t0
        t0 = time.perf_counter()
        layer = static.stage.GetRootLayer()
        water_decls = [d for label, got in decls if label != "state" for d in got]
        state_decls = [d for label, got in decls if label == "state" for d in got]
        declare(layer, water_decls + state_decls)
        set_layer_time(layer, fps, 0.0, float(frames - 1))
        export_layer(layer, os.path.join(staging, STATIC_NAME))
        sets = {}
        if chunks:
            export_layer(manifest_layer(water_decls, fps), os.path.join(staging, f"{WATER_SET}.manifest.usda"))
            sets[WATER_SET] = ([chunk_name(c) for c in range(len(chunks))], [a for a, _ in chunks],
                               f"{WATER_SET}.manifest.usda")
        if has_state:
            export_layer(manifest_layer(state_decls, fps), os.path.join(staging, f"{STATE_SET}.manifest.usda"))
            sets[STATE_SET] = ([STATE_NAME], [0], f"{STATE_SET}.manifest.usda")
        root = root_layer(layer, os.path.basename(folder), sets, fps, 0.0, float(frames - 1))
        commit(staging, out_path, root)
        tm.stitch = time.perf_counter() - t0
    finally:
        if os.path.isdir(staging):
            shutil.rmtree(staging, ignore_errors=True)
    for note in notes:
        warnings.warn(note, stacklevel=2)
    return out_path
