"""`warpwater render --workers K` on a local Ray (warpwater.render.distributed) and `--resume`
(warpwater.render.frame_job): the frames of 2 workers are the serial frames byte for byte, a killed
worker's frame is rendered again, a resumed job keeps its frames and refuses a changed scene or
option, and bad --workers / --ray-address / option combinations are refused by name.

One Ray session (2 CPUs) is shared by the module's tests (``cmd_render`` uses a session this
process already has); one test runs the command in a subprocess, where warpwater starts and stops
its own Ray."""

import argparse
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import pytest

pytest.importorskip("pxr")
ray = pytest.importorskip("ray")

from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.render import distributed  # noqa: E402
from warpwater.render.cli import add_render_parser, cmd_render  # noqa: E402
from warpwater.render.frame_job import manifest_path  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
POND = os.path.join(REPO, "usd_assets", "pond_sines.usda")
FRAMES = 4
SMALL = ("--width", "32", "--height", "18", "--supersample", "1", "--frames", str(FRAMES), "--quiet")
NAMES = [f"f_{k:04d}.npy" for k in range(FRAMES)]


def run_cli(scene, out, *argv):
    parser = argparse.ArgumentParser(prog="warpwater")
    sub = parser.add_subparsers(dest="command")
    add_render_parser(sub)
    return cmd_render(parser.parse_args(["render", str(scene), "--out", str(out), *SMALL, *map(str, argv)]))


def frame_bytes(folder):
    return [(folder / n).read_bytes() for n in NAMES]


@pytest.fixture(scope="module")
def ray_session():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.ERROR)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The serial (one-process) frames of the pond, as bytes."""
    folder = tmp_path_factory.mktemp("serial")
    assert run_cli(POND, folder / "f.npy") == 0
    frames = frame_bytes(folder)
    assert len(set(frames)) == FRAMES  # the sines move: every frame differs, so a swapped frame is seen
    return frames


def test_workers_match_serial(ray_session, serial, tmp_path):
    assert run_cli(POND, tmp_path / "f.npy", "--workers", 2) == 0
    assert frame_bytes(tmp_path) == serial
    assert sorted(os.listdir(tmp_path)) == sorted(NAMES + ["f.npy.render.json"])  # no temporary files left


def test_killed_worker_retried_then_resume_keeps_frames(ray_session, serial, tmp_path, monkeypatch):
    flag = tmp_path / "kill"
    flag.write_text("2")
    monkeypatch.setenv(distributed.KILL_ENV, str(flag))
    out = tmp_path / "o" / "f.npy"
    assert run_cli(POND, out, "--workers", 2) == 0
    assert not flag.exists()  # the worker of frame 2 removed it and exited; Ray ran the frame again
    assert frame_bytes(out.parent) == serial
    # a job stopped after frames 0 and 2: --resume renders 1 and 3 only, the same bytes
    for k in (1, 3):
        os.remove(out.parent / NAMES[k])
    kept = {k: os.stat(out.parent / NAMES[k]).st_mtime_ns for k in (0, 2)}
    time.sleep(0.01)
    assert run_cli(POND, out, "--workers", 2, "--resume") == 0
    assert {k: os.stat(out.parent / NAMES[k]).st_mtime_ns for k in (0, 2)} == kept
    assert frame_bytes(out.parent) == serial


def test_resume_refuses_changed_scene_or_options(serial, tmp_path):
    scene = tmp_path / "pond.usda"
    shutil.copy(POND, scene)
    out = tmp_path / "r" / "f.npy"
    assert run_cli(scene, out, "--resume") == 0  # a first --resume starts the job and writes the manifest
    assert frame_bytes(out.parent) == serial
    os.remove(out.parent / NAMES[3])
    with pytest.raises(WarpwaterError, match=r"--resume: options changed .*--exposure 1\.0 -> 2\.0"):
        run_cli(scene, out, "--resume", "--exposure", 2)
    with pytest.raises(WarpwaterError, match=r"--resume: options changed .*--time"):
        run_cli(scene, out, "--resume", "--time", 0.5)
    scene.write_text(scene.read_text() + "\n# edited\n")
    with pytest.raises(WarpwaterError, match=r"--resume: the scene .* changed"):
        run_cli(scene, out, "--resume")
    assert sorted(os.listdir(out.parent)) == sorted(NAMES[:3] + ["f.npy.render.json"])  # nothing written
    os.remove(manifest_path(str(out)))
    with pytest.raises(WarpwaterError, match=r"--resume: 3 frame\(s\) .* exist but no manifest"):
        run_cli(scene, out, "--resume")


@pytest.mark.parametrize("workers", [0, -2, 2000])
def test_bad_workers_refused(workers, tmp_path):
    with pytest.raises(WarpwaterError, match=r"--workers must be an integer in \[1, 1024\]"):
        run_cli(POND, tmp_path / "f.npy", "--workers", workers)
    assert os.listdir(tmp_path) == []


def test_raytraced_caustics_refused_with_workers_or_resume(tmp_path):
    with pytest.raises(WarpwaterError, match=r"--caustics raytrace .* cannot be used with --workers"):
        run_cli(POND, tmp_path / "f.npy", "--workers", 2, "--caustics", "raytrace")
    with pytest.raises(WarpwaterError, match=r"--caustics raytrace .* cannot be used with --resume"):
        run_cli(POND, tmp_path / "f.npy", "--resume", "--caustics", "raytrace")
    assert os.listdir(tmp_path) == []


def test_unreachable_ray_address_refused_quickly(tmp_path):
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(WarpwaterError, match=rf"--ray-address '127\.0\.0\.1:{port}': nothing answers"):
        run_cli(POND, tmp_path / "f.npy", "--workers", 2, "--ray-address", f"127.0.0.1:{port}")
    assert time.perf_counter() - t0 < distributed.CONNECT_TIMEOUT_S + 2.0
    with pytest.raises(WarpwaterError, match=r"--ray-address 'nowhere' is not host:port"):
        run_cli(POND, tmp_path / "f.npy", "--ray-address", "nowhere")
    assert os.listdir(tmp_path) == []


def test_without_ray_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(WarpwaterError, match=r'--workers 2 needs Ray, which is not installed: pip install "warpwater\[distributed\]"'):
        run_cli(POND, tmp_path / "f.npy", "--workers", 2)
    assert os.listdir(tmp_path) == []


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([REPO] + [p for p in [env.get("PYTHONPATH")] if p])
    env.pop(distributed.KILL_ENV, None)
    return env


def test_command_starts_and_stops_its_own_ray(serial, tmp_path):
    out = tmp_path / "f.npy"
    argv = [sys.executable, "-m", "warpwater", "render", POND, "--out", str(out), *SMALL, "--workers", "2"]
    done = subprocess.run(argv, capture_output=True, text=True, env=_env(), timeout=300)
    assert done.returncode == 0, done.stderr
    assert frame_bytes(tmp_path) == serial
    bad = subprocess.run(argv[:-1] + ["0"], capture_output=True, text=True, env=_env(), timeout=120)
    assert bad.returncode == 2
    lines = [r for r in bad.stderr.strip().splitlines() if not r.startswith("Warp CUDA warning")]  # no driver here
    assert lines == ["warpwater render: error: --workers must be an integer in [1, 1024], got 0"]


def test_import_and_help_do_not_import_ray():
    code = ("import sys, warpwater; warpwater.load_all(); from warpwater.cli.main import build_parser; "
            "import warpwater.render.cli; build_parser().format_help(); print(sorted(m for m in sys.modules "
            "if m == 'ray' or m.startswith('ray.')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def _ray_daemons() -> set:
    """Pids of the Ray daemons (raylet, gcs_server) running on this machine (Linux /proc)."""
    pids = set()
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                cmd = f.read().split(b"\0")[0]
        except OSError:
            continue
        if os.path.basename(cmd) in (b"raylet", b"gcs_server"):
            pids.add(pid)
    return pids


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
def test_sigterm_stops_the_job_and_its_ray(tmp_path):
    before = _ray_daemons()
    out = tmp_path / "f.npy"
    argv = [sys.executable, "-m", "warpwater", "render", POND, "--out", str(out), "--width", "32", "--height", "18",
            "--supersample", "1", "--frames", "400", "--workers", "2"]
    p = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True, env=_env())
    try:
        for line in p.stderr:  # the workers are still loading Warp and the scene when Ray has started
            if "note: Ray started" in line:
                break
        p.send_signal(signal.SIGTERM)
        rest = p.stderr.read()
        assert p.wait(timeout=60) == 143, rest
    finally:
        if p.poll() is None:
            p.kill()
    assert rest.strip().splitlines()[-1] == "warpwater render: terminated"
    deadline = time.time() + 10.0
    while _ray_daemons() - before and time.time() < deadline:
        time.sleep(0.2)
    assert not _ray_daemons() - before  # the command's own Ray is gone
    names = os.listdir(tmp_path)
    assert "f.npy.render.json" in names and not [n for n in names if n.startswith(".ww-")]
    assert len(names) < 401  # stopped before the end


def test_screen_space_passes_and_volume_match_serial(ray_session, serial, tmp_path):
    """The frame passes but --caustics raytrace keep no state between frames: with them, 2 workers
    (each rendering some of the frames, in any order) still give the serial bytes."""
    opts = ("--caustics", "texture", "--reflections", "hybrid", "--refraction", "screen",
            "--scattering", "0.05", "0.08", "0.1", "--volume", "shafts", "--volume-steps", "4")
    assert run_cli(POND, tmp_path / "s" / "f.npy", *opts) == 0
    assert run_cli(POND, tmp_path / "p" / "f.npy", *opts, "--workers", 2) == 0
    passes = frame_bytes(tmp_path / "s")
    assert len(set(passes)) == FRAMES and all(a != b for a, b in zip(passes, serial))  # the options took effect
    assert frame_bytes(tmp_path / "p") == passes


def test_ray_address_joins_a_running_cluster(ray_session, serial, tmp_path):
    """A second process joins the module's Ray session by its address and leaves it running."""
    address = ray_session.get_runtime_context().gcs_address
    out = tmp_path / "f.npy"
    argv = [sys.executable, "-m", "warpwater", "render", POND, "--out", str(out), *SMALL, "--ray-address", address]
    done = subprocess.run(argv, capture_output=True, text=True, env=_env(), timeout=300)
    assert done.returncode == 0, done.stderr
    assert frame_bytes(tmp_path) == serial
    assert ray_session.is_initialized() and ray_session.get(ray_session.put(7)) == 7  # still up
