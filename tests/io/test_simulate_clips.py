"""`warpwater simulate --workers K` (warpwater.scene_parallel, warpwater.io.usd_clips): the stage
stitched from value clips resolves, for every attribute of every prim, the serial stage's value at
the default time, at every time sample, between samples (across chunk boundaries too) and outside
the range, exactly; it passes every registered pxr.UsdValidation validator; bad --workers,
--ray-address and clip folders are refused before any work; a job that fails writes nothing.

One Ray session (2 CPUs) is shared by the module's tests (``simulate_parallel`` uses a session this
process already has); one test runs the command in a subprocess that starts its own Ray."""

import logging
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("pxr")
ray = pytest.importorskip("ray")

from pxr import Sdf, Usd, UsdValidation  # noqa: E402

import warpwater as ww  # noqa: E402
from warpwater import ray_session  # noqa: E402
from warpwater.cli.main import main  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.io.usd_clips import clip_folder  # noqa: E402
from warpwater.scene_parallel import FAIL_ENV, SceneSource, plan_chunks, simulate_parallel  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ASSETS = os.path.join(REPO, "usd_assets")
CRATES = SceneSource(os.path.join(ASSETS, "crates_lake.usda"), resolution=17)  # Gerstner + 5 floating bodies
FRAMES, CHUNK = 12, 5  # chunks [0, 5), [5, 10), [10, 12)


@pytest.fixture(scope="module")
def ray_session_2():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    yield ray
    ray.shutdown()


def serial_and_clips(tmp, source, frames, chunk, write=None):
    serial = ww.simulate(source.load(), os.path.join(tmp, "serial.usda"), frames=frames, progress=False, write=write)
    clips = simulate_parallel(source, os.path.join(tmp, "clips.usda"), frames=frames, workers=2, chunk=chunk,
                              progress=False, write=write)
    return serial, clips


def _equal(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    try:
        return np.array_equal(np.asarray(a), np.asarray(b))
    except (TypeError, ValueError):
        return a == b


def assert_same_stage(serial_path, clip_path) -> int:
    """Every prim, attribute (type, interpolation, time samples) and relationship of the serial
    stage is in the clip stage with the same value at the default time, every time sample, a
    quarter and half a frame after each, and before / after the range; returns the values compared."""
    s, p = Usd.Stage.Open(serial_path), Usd.Stage.Open(clip_path)
    for get in ("GetStartTimeCode", "GetEndTimeCode", "GetTimeCodesPerSecond", "GetFramesPerSecond"):
        assert getattr(s, get)() == getattr(p, get)(), get
    for key in ("upAxis", "metersPerUnit", "kilogramsPerUnit", "defaultPrim"):
        assert s.GetMetadata(key) == p.GetMetadata(key), key
    paths = [x.GetPath() for x in s.Traverse()]
    assert paths == [x.GetPath() for x in p.Traverse()]
    compared = 0
    for path in paths:
        a, b = s.GetPrimAtPath(path), p.GetPrimAtPath(path)
        assert (a.GetTypeName(), a.GetAppliedSchemas()) == (b.GetTypeName(), b.GetAppliedSchemas()), path
        assert [x.GetName() for x in a.GetAttributes()] == [x.GetName() for x in b.GetAttributes()], path
        for r in a.GetRelationships():
            assert r.GetTargets() == b.GetRelationship(r.GetName()).GetTargets(), r.GetPath()
        for x in a.GetAttributes():
            y = b.GetAttribute(x.GetName())
            assert x.GetTypeName() == y.GetTypeName() and x.GetMetadata("interpolation") == \
                y.GetMetadata("interpolation"), x.GetPath()
            times = x.GetTimeSamples()
            assert times == y.GetTimeSamples(), x.GetPath()
            for t in [Usd.TimeCode.Default(), *times, *(c + 0.5 for c in times), *(c + 0.25 for c in times), -1.0, 1e3]:
                assert _equal(x.Get(t), y.Get(t)), (x.GetPath(), t)
                compared += 1
    return compared


def validation_errors(path):
    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadAllValidators()
    assert len(validators) >= 20  # usd-core 26.8 registers 28 (geom, shade, physics, lux, utils, ...)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in UsdValidation.ValidationContext(validators).Validate(
        Usd.Stage.Open(path))]


@pytest.fixture(scope="module")
def crates(ray_session_2, tmp_path_factory):
    return serial_and_clips(str(tmp_path_factory.mktemp("crates")), CRATES, FRAMES, CHUNK)


def test_plan_chunks_cover_the_frames():
    for frames, workers, chunk in [(1, 2, None), (12, 2, 5), (100, 3, None), (7, 4, 7), (48, 2, None)]:
        chunks = plan_chunks(frames, workers, chunk)
        assert chunks[0][0] == 0 and chunks[-1][1] == frames
        assert all(b0 == a1 for (_, b0), (a1, _) in zip(chunks, chunks[1:])) and all(a < b for a, b in chunks)
    assert plan_chunks(48, 2) == [(0, 8), (8, 16), (16, 24), (24, 32), (32, 40), (40, 48)]  # MIN_CHUNK 8


def test_bodies_on_gerstner_match_serial(crates):
    serial, clips = crates
    assert assert_same_stage(serial, clips) > 1000
    folder = clip_folder(clips)
    assert sorted(os.listdir(folder)) == ["state.manifest.usda", "state.usdc", "static.usdc", "water.manifest.usda",
                                          "water_0000.usdc", "water_0001.usdc", "water_0002.usdc"]
    assert not [n for n in os.listdir(os.path.dirname(clips)) if n.startswith(".ww-")]  # no staging left
    stage = Usd.Stage.Open(clips)
    points = stage.GetPrimAtPath("/World/Lake").GetAttribute("points")
    assert points.GetResolveInfo(4.5).GetSource() == Usd.ResolveInfoSourceValueClips  # really from the clips
    for layer in (stage.GetRootLayer(), Sdf.Layer.FindOrOpen(os.path.join(folder, "static.usdc"))):
        sampled = []
        layer.Traverse("/", lambda p: sampled.append(p) if p.IsPropertyPath() and layer.GetNumTimeSamplesForPath(p)
                       else None)
        assert sampled == []  # every time sample lives in a clip
    chunk1 = Sdf.Layer.FindOrOpen(os.path.join(folder, "water_0001.usdc"))
    assert chunk1.ListTimeSamplesForPath("/World/Lake.points") == [5.0, 6.0, 7.0, 8.0, 9.0, 10.0]  # + next chunk's first


def test_clip_stage_passes_usd_validation(crates):
    serial, clips = crates
    assert validation_errors(serial) == []  # the control: the validators pass a serial stage
    assert validation_errors(clips) == []


def test_dynamic_layer_and_moving_hull_match_serial(ray_session_2, tmp_path):
    """boat_bay: a dynamic layer following the boat, its hull a moving source, three coupled crates:
    everything is state, one task writes it (no water chunks)."""
    source = SceneSource(os.path.join(ASSETS, "boat_bay.usda"), resolution=17)
    serial, clips = serial_and_clips(str(tmp_path), source, 6, 2)
    assert assert_same_stage(serial, clips) > 500
    assert "water_0000.usdc" not in os.listdir(clip_folder(clips))
    stage = Usd.Stage.Open(clips)
    hull = stage.GetPrimAtPath("/World/Boat/Hull").GetAttribute("points")
    assert len(hull.GetTimeSamples()) == 6 and hull.GetResolveInfo(2).GetSource() == Usd.ResolveInfoSourceValueClips


def test_spectral_foam_is_state_points_are_chunked(ray_session_2, tmp_path):
    """The spectral ocean's foam decays from the last frame (state): with foam written the water
    runs in the state task; without it, in chunks. Both match serial."""
    source = SceneSource(os.path.join(ASSETS, "ocean_spectral.usda"), resolution=17)
    serial, clips = serial_and_clips(str(tmp_path / "foam"), source, 8, 3)
    assert assert_same_stage(serial, clips) > 200
    assert "water_0000.usdc" not in os.listdir(clip_folder(clips))
    serial, clips = serial_and_clips(str(tmp_path / "nofoam"), source, 8, 3, write="points,normals")
    assert assert_same_stage(serial, clips) > 200
    assert sorted(n for n in os.listdir(clip_folder(clips)) if n.startswith("water_")) == \
        ["water_0000.usdc", "water_0001.usdc", "water_0002.usdc"]


def test_hull_on_chunked_spectral_sea_matches_serial(ray_session_2, tmp_path):
    """hull_sea: the body's task queries the spectral ocean without the surface's updates beside
    it (the sea's points are chunked in other workers): the same poses as the serial loop."""
    source = SceneSource(os.path.join(ASSETS, "hull_sea.usda"), resolution=17)
    serial, clips = serial_and_clips(str(tmp_path), source, 6, 2, write="points,normals")
    assert assert_same_stage(serial, clips) > 200
    names = os.listdir(clip_folder(clips))
    assert "state.usdc" in names and "water_0002.usdc" in names


def test_one_frame_and_binary_root_match_serial(ray_session_2, tmp_path):
    for frames, name in [(1, "one.usda"), (5, "five.usdc")]:
        serial = ww.simulate(CRATES.load(), tmp_path / f"s_{name}", frames=frames, progress=False, start_time=0.5)
        clips = simulate_parallel(CRATES, tmp_path / name, frames=frames, workers=2, chunk=2, progress=False,
                                  start_time=0.5)
        assert assert_same_stage(serial, clips) > 100


def test_failed_chunk_writes_nothing_and_keeps_the_old_output(ray_session_2, tmp_path, monkeypatch):
    out = tmp_path / "o.usda"
    monkeypatch.setenv(FAIL_ENV, "1")
    with pytest.raises(RuntimeError, match=r"chunk 1 \(frames 5\.\.9\): RuntimeError: .*test hook"):
        simulate_parallel(CRATES, out, frames=FRAMES, workers=2, chunk=CHUNK, progress=False)
    assert os.listdir(tmp_path) == []  # no output, no clip folder, no staging folder
    out.write_text("old")
    os.mkdir(clip_folder(out))
    (tmp_path / "o.clips" / "old.usdc").write_text("old clip")
    with pytest.raises(RuntimeError, match=r"chunk 1"):
        simulate_parallel(CRATES, out, frames=FRAMES, workers=2, chunk=CHUNK, progress=False)
    assert sorted(os.listdir(tmp_path)) == ["o.clips", "o.usda"] and out.read_text() == "old"
    assert os.listdir(tmp_path / "o.clips") == ["old.usdc"]


def test_bad_workers_chunk_and_clip_folder_refused(tmp_path, capsys):
    out = str(tmp_path / "a.usda")
    base = ["simulate", CRATES.path, "--out", out, "--frames", "4", "--quiet"]
    for bad in ("0", "-1"):
        assert main(base + ["--workers", bad]) == 2
        assert capsys.readouterr().err.strip().splitlines()[-1] == \
            f"warpwater simulate: error: --workers must be an integer in [1, 1024], got {bad}"
    assert main(base + ["--chunk", "2"]) == 2
    assert "--chunk splits the frames into value clips for --workers K > 1" in capsys.readouterr().err
    assert main(base + ["--workers", "2", "--chunk", "0"]) == 2
    assert "--chunk must be an integer in [1, 100000], got 0" in capsys.readouterr().err
    with pytest.raises(WarpwaterError, match=r"workers \(--workers\) must be an integer in \[1, 1024\], got 0"):
        simulate_parallel(CRATES, out, frames=4, workers=0)
    (tmp_path / "a.clips").write_text("a file")  # the clip folder's name taken by a file
    with pytest.raises(WarpwaterError, match=r"its clip folder '.*a\.clips' exists and is not a folder"):
        simulate_parallel(CRATES, out, frames=4, workers=2)
    assert sorted(os.listdir(tmp_path)) == ["a.clips"] and (tmp_path / "a.clips").read_text() == "a file"
    if os.geteuid() != 0:  # root writes into a 0500 folder; the file case above is checked for everyone
        os.remove(tmp_path / "a.clips")
        os.mkdir(tmp_path / "a.clips", 0o500)
        with pytest.raises(WarpwaterError, match=r"its clip folder '.*a\.clips' is not writable"):
            simulate_parallel(CRATES, out, frames=4, workers=2)


def test_unreachable_ray_address_refused_quickly(tmp_path):
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(WarpwaterError, match=rf"--ray-address '127\.0\.0\.1:{port}': nothing answers"):
        simulate_parallel(CRATES, tmp_path / "a.usda", frames=4, workers=2, ray_address=f"127.0.0.1:{port}")
    assert time.perf_counter() - t0 < ray_session.CONNECT_TIMEOUT_S + 2.0
    assert os.listdir(tmp_path) == []


def test_without_ray_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(WarpwaterError, match=r'--workers 2 needs Ray, which is not installed: pip install "warpwater\[distributed\]"'):
        simulate_parallel(CRATES, tmp_path / "a.usda", frames=4, workers=2)
    assert os.listdir(tmp_path) == []


def test_command_starts_its_own_ray_and_matches_serial(crates, tmp_path):
    serial, _ = crates
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([REPO] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    env.pop(FAIL_ENV, None)
    out = tmp_path / "c.usda"
    argv = [sys.executable, "-m", "warpwater", "simulate", CRATES.path, "--out", str(out), "--frames", str(FRAMES),
            "--resolution", "17", "--workers", "2", "--chunk", "4", "--quiet"]
    done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().startswith(f"wrote {out} and {tmp_path / 'c.clips'}{os.sep} (12 frames, 2 workers")
    assert assert_same_stage(serial, str(out)) > 1000
    one = subprocess.run(argv[:-5] + ["--quiet"], capture_output=True, text=True, env=env, timeout=300)
    assert one.returncode == 0, one.stderr  # --workers 1 (the default): one file, the old clips left alone
    stage = Usd.Stage.Open(str(out))
    assert stage.GetRootLayer().subLayerPaths == []
    assert assert_same_stage(serial, str(out)) > 1000


def test_sigterm_mid_job_leaves_nothing(tmp_path):
    """SIGTERM while the tasks run: exit 143, the staging folder removed, no OUT, no OUT.clips."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([REPO] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    env.pop(FAIL_ENV, None)
    argv = [sys.executable, "-m", "warpwater", "simulate", os.path.join(ASSETS, "pond_sines.usda"), "--out",
            str(tmp_path / "p.usda"), "--frames", "2000", "--resolution", "64", "--workers", "2"]
    p = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True, env=env)
    try:
        for line in p.stderr:
            if "note: Ray started" in line:
                break
        time.sleep(1.0)  # the tasks are running (or their workers loading)
        p.send_signal(signal.SIGTERM)
        rest = p.stderr.read()
        assert p.wait(timeout=60) == 143, rest
    finally:
        if p.poll() is None:
            p.kill()
    assert rest.strip().splitlines()[-1] == "warpwater simulate: terminated"
    assert os.listdir(tmp_path) == []
