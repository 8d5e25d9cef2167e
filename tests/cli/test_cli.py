"""The `warpwater` command end to end into temporary folders (CPU, tiny grids)."""

import glob
import os
import subprocess
import sys

import numpy as np
import pytest

from warpwater.cli.main import main

pxr = pytest.importorskip("pxr")
from warpwater.io import read_scene, read_water_frames, validate_stage  # noqa: E402

ASSETS = os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets")


def run(*args):
    return main([str(a) for a in args])


def test_demo_writes_valid_animated_stage(tmp_path, capsys):
    assert run("demo", "--out", tmp_path / "d", "--frames", 4, "--resolution", 9, "--quiet",
               "--image-size", 48, 27) == 0
    path = tmp_path / "d" / "demo.usda"
    assert path.is_file() and "wrote" in capsys.readouterr().out
    assert validate_stage(str(path)) == []
    frames = read_water_frames(str(path))
    assert list(frames.time_codes) == [0.0, 1.0, 2.0, 3.0]  # points time-sampled for every frame
    assert frames.points.shape == (4, 81, 3)
    assert not np.allclose(frames.points[0], frames.points[1])  # the water moves
    scene = read_scene(str(path))
    assert scene.camera is not None and scene.sun is not None and scene.fps == 24.0
    assert scene.water[0].model_name == "layered"
    assert scene.water[0].attributes["layers"] == ["spectral", "sines"]  # the FFT ocean plus fBm detail
    assert frames.primvars["foam"].shape == (4, 81)
    png = (tmp_path / "d" / "demo.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(png[16:20], "big") == 48  # IHDR width
    assert sorted(os.listdir(tmp_path / "d")) == ["demo.png", "demo.usda"]  # no temp files left


def test_simulate_round_trip_reproduces_demo(tmp_path):
    """Re-simulating the demo's own stage gives the same surface: parameters survive in USD."""
    run("demo", "--out", tmp_path, "--frames", 2, "--resolution", 9, "--quiet", "--no-image")
    again = tmp_path / "again.usda"
    assert run("simulate", tmp_path / "demo.usda", "--out", again, "--frames", 2, "--quiet") == 0
    a = read_water_frames(str(tmp_path / "demo.usda"))
    b = read_water_frames(str(again))
    np.testing.assert_allclose(b.points, a.points, atol=1e-5)
    assert validate_stage(str(again)) == []


@pytest.mark.parametrize("asset", sorted(glob.glob(os.path.join(ASSETS, "*.usda"))), ids=os.path.basename)
def test_simulate_every_asset(tmp_path, asset):
    assert validate_stage(asset) == []
    out = tmp_path / "out.usdc"
    assert run("simulate", asset, "--out", out, "--frames", 2, "--resolution", 9, "--quiet") == 0
    assert validate_stage(str(out)) == []
    src, dst = read_scene(asset), read_scene(str(out))
    assert [w.path for w in dst.water] == [w.path for w in src.water]
    assert len(dst.meshes) == len(src.meshes)
    assert dst.camera is not None and dst.sun is not None


def _scene_with(tmp_path, body):
    path = tmp_path / "scene.usda"
    path.write_text('#usda 1.0\n(\n    defaultPrim = "World"\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n\n'
                    'def Xform "World"\n{\n    def Xform "Water"\n    {\n' + body + "\n    }\n}\n")
    return path


@pytest.mark.parametrize("body,message", [
    ('        custom token warpwater:model = "tsunami"', "unknown wave model 'tsunami'"),
    ('        custom token warpwater:model = "gerstner"\n        custom double[] warpwater:wavelengths = [10]\n'
     '        custom double[] warpwater:amplitudes = [1]\n        custom double[] warpwater:directions = [0]\n'
     '        custom double[] warpwater:steepness = [2]', "sum\\(Q_i \\* k_i \\* A_i\\)"),
    ('        custom token warpwater:model = "sines"\n        custom double[] warpwater:wavelengths = [-3]\n'
     '        custom double[] warpwater:amplitudes = [1]\n        custom double[] warpwater:directions = [0]', "wavelength must be > 0"),
    ('        custom token warpwater:model = "sines"\n        custom int warpwater:octaves = 4\n'
     '        custom double warpwater:amplitude = nan', "amplitude must be finite"),
    ('        custom token warpwater:model = "gerstner"\n        custom double warpwater:wind_speed = 5\n'
     '        custom int2 warpwater:resolution = (0, 8)', r"resolution\[0\]"),
])
def test_bad_scene_is_a_clear_error(tmp_path, capsys, body, message):
    scene = _scene_with(tmp_path, body)
    out = tmp_path / "out.usda"
    assert run("simulate", scene, "--out", out, "--frames", 2, "--quiet") == 2
    err = capsys.readouterr().err
    assert "error" in err
    import re
    assert re.search(message, err), err
    assert not out.exists()


def test_bad_paths(tmp_path, capsys):
    asset = os.path.join(ASSETS, "lake_gerstner.usda")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for args in (("simulate", tmp_path / "missing.usda", "--out", tmp_path / "o.usda"),
                 ("simulate", asset, "--out", blocker / "o.usda"),
                 ("simulate", asset, "--out", tmp_path / "o.txt"),
                 ("simulate", asset, "--out", tmp_path / "o.usda", "--water", "/World/Nope"),
                 ("simulate", asset, "--out", tmp_path / "o.usda", "--frames", 0),
                 ("demo", "--out", blocker)):
        assert run(*args, "--quiet") == 2, args
    err = capsys.readouterr().err
    for needle in ("missing.usda", "/World/Nope", "frames", ".txt"):
        assert needle in err
    assert sorted(os.listdir(tmp_path)) == ["file"]


def test_bench_quick_json(tmp_path):
    out = tmp_path / "bench.json"
    assert run("bench", "waves", "--quick", "--repeats", 1, "--json", out) == 0
    import json
    rows = [r for r in json.loads(out.read_text()) if "meta" not in r]
    assert {r["case"] for r in rows} == {"sines", "sines_sharp_warp", "gerstner"}
    for r in rows:
        assert r["ms"] > 0 and r["baseline_ms"] > 0
        assert r["error"] < 1e-4  # float32 vs float64 over |x| < 200 m: ~ k |x| 6e-8


def test_console_script_help():
    exe = os.path.join(os.path.dirname(sys.executable), "warpwater")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "warpwater"]
    out = subprocess.run(cmd + ["demo", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--frames" in out.stdout


def test_flow_map_path_is_relative_to_the_stage(tmp_path, monkeypatch):
    """warpwater:flow_map = "current.npy" resolves beside the stage, whatever the working folder."""
    from warpwater.flow import FlowMap

    scenes = tmp_path / "scenes"
    scenes.mkdir()
    FlowMap.uniform((0.7, -0.2), size=(20.0, 20.0)).save_npy(scenes / "current.npy")
    body = ('        custom token warpwater:model = "flow"\n        custom string warpwater:flow_map = "current.npy"\n'
            '        custom double2 warpwater:flow_size = (20, 20)\n        custom double2 warpwater:size = (20, 20)\n'
            '        custom int2 warpwater:resolution = (5, 5)')
    stage = _scene_with(scenes, body)
    monkeypatch.chdir(tmp_path)
    assert run("simulate", stage, "--out", tmp_path / "river.usda", "--frames", 2, "--quiet") == 0
    import warpwater as ww

    model = ww.load_scene(str(stage)).water[0].model
    v = model.evaluate([[1.0, 2.0]], 0.0).numpy()["velocity"][0]
    np.testing.assert_allclose(v[[0, 2]], [0.7, -0.2], atol=1e-6)


def test_simulate_refuses_to_overwrite_its_scene_unless_forced(tmp_path, capsys):
    scene = tmp_path / "lake.usda"
    scene.write_bytes(open(os.path.join(ASSETS, "lake_gerstner.usda"), "rb").read())
    before = scene.read_bytes()
    assert run("simulate", scene, "--out", scene, "--frames", 2, "--resolution", 5, "--quiet") == 2
    err = capsys.readouterr().err
    assert "is the scene's own file" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert scene.read_bytes() == before and sorted(os.listdir(tmp_path)) == ["lake.usda"]
    assert run("simulate", scene, "--out", scene, "--frames", 2, "--resolution", 5, "--quiet", "--force") == 0
    assert read_water_frames(str(scene)).points.shape[:2] == (2, 25)


@pytest.mark.parametrize("fps", ["1e-300", "0", "nan", "inf"])
def test_simulate_fps_error_names_fps(tmp_path, capsys, fps):
    asset = os.path.join(ASSETS, "lake_gerstner.usda")
    assert run("simulate", asset, "--out", tmp_path / "o.usda", "--fps", fps, "--quiet") == 2
    err = capsys.readouterr().err
    assert "fps must be a frame rate in [0.001, 1e+06]" in err and "points" not in err
    assert os.listdir(tmp_path) == []


def test_simulate_notes_bodies_that_sink(tmp_path, capsys):
    """A body denser than the water: one note line naming it (and the run succeeds)."""
    text = open(os.path.join(ASSETS, "crates_lake.usda")).read().replace("physics:density = 400",
                                                                         "physics:density = 2400", 1)
    scene = tmp_path / "heavy.usda"
    scene.write_text(text)
    assert run("simulate", scene, "--out", tmp_path / "o.usda", "--frames", 2, "--resolution", 5, "--quiet") == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if "note:" in line]
    assert len(notes) == 1 and "/World/Crates/CrateA" in notes[0] and "sinks" in notes[0], notes
