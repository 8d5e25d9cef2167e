"""`warpwater bench --peer blender`: skipped with one note where no interpreter has bpy (the rest of
the bench runs); the warpwater side's pieces; the Blender side (warpwater/bench/blender_ocean.py)
in-process where bpy imports here, and through a subprocess where $WARPWATER_BPY_PYTHON names an
interpreter with bpy (e.g. /tmp/venv-bpy/bin/python)."""

import importlib.util
import math
import os
import sys

import numpy as np
import pytest

from warpwater.bench import peer_blender, runner
from warpwater.core import WarpwaterError


def _no_bpy(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(peer_blender.importlib.util, "find_spec",
                        lambda name, *a, **k: None if name == "bpy" else real(name, *a, **k))
    monkeypatch.delenv(peer_blender.PYTHON_ENV, raising=False)


def test_skipped_without_bpy_and_the_rest_runs(monkeypatch, capsys):
    _no_bpy(monkeypatch)
    rows = runner.run_bench("waves", device="cpu", repeats=1, quick=True, peer="blender")
    out = capsys.readouterr().out
    notes = [line for line in out.splitlines() if line.startswith("peer blender: skipped (")]
    assert len(notes) == 1 and "bpy is not importable" in notes[0] and peer_blender.PYTHON_ENV in notes[0]
    assert rows and all(r["area"] == "waves" for r in rows)
    assert runner.run_bench(device="cpu", peer="blender", echo=False) == []  # --peer alone: no other area


def test_named_interpreter_without_bpy_is_an_error(monkeypatch):
    if importlib.util.find_spec("bpy") is not None:
        pytest.skip("this interpreter has bpy")
    monkeypatch.delenv(peer_blender.PYTHON_ENV, raising=False)
    with pytest.raises(WarpwaterError, match="--peer-python .* cannot import bpy"):
        peer_blender.find_bpy_python(sys.executable)
    monkeypatch.setenv(peer_blender.PYTHON_ENV, "/nonexistent/python")
    with pytest.raises(WarpwaterError, match=r"\$WARPWATER_BPY_PYTHON '/nonexistent/python' cannot be run"):
        peer_blender.find_bpy_python()
    with pytest.raises(WarpwaterError, match="--peer must be one of blender"):
        runner.run_bench(peer="houdini")


def test_cli_options():
    from warpwater.cli.main import build_parser

    args = build_parser().parse_args(["bench", "--peer", "blender", "--peer-python", "/tmp/venv-bpy/bin/python"])
    assert args.area is None and args.peer == "blender" and args.peer_python == "/tmp/venv-bpy/bin/python"
    assert build_parser().parse_args(["bench"]).peer is None


def test_warpwater_frames_and_grid():
    """The warpwater side's mesh is (N + 1)^2 vertices one texel apart over the patch."""
    res = peer_blender.warpwater_frames(64, ("points",), 2, "cpu")
    assert res["vertices"] == 65 * 65 and len(res["samples"]) == 2 and res["ms"] > 0
    kwargs, note = peer_blender.surface_kwargs(("points",))
    assert (kwargs == {"outputs": ("points",)} and note is None) or (kwargs == {} and "outputs=" in note)
    if kwargs:  # with output-driven surfaces nothing traces rays here: the BVH is never built
        assert res["has_bvh"] is False and res["note"] is None


def test_warpwater_job_writes_the_frames(tmp_path):
    from pxr import Usd, UsdGeom

    scene = peer_blender.write_job_scene(64, str(tmp_path / "scene.usda"), "cpu")
    out = tmp_path / "job.usdc"
    res = peer_blender.warpwater_job(scene, str(out), 3, "cpu")
    assert res["wall_s"] > 0
    stage = Usd.Stage.Open(str(out))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh) and UsdGeom.Mesh(p).GetPointsAttr().GetNumTimeSamples()]
    assert len(meshes) == 1
    pts = UsdGeom.Mesh(meshes[0]).GetPointsAttr()
    assert pts.GetNumTimeSamples() == 3 and len(pts.Get(0.0)) == 65 * 65


def test_format_rows_shows_goal_pass_and_failure():
    ok = peer_blender._row("frame_displacement", 256, "cpu", 10.0, 25.0, "4.5")
    bad = peer_blender._failed("usd_job", 256, "cpu", RuntimeError("boom"))
    assert ok["speedup"] == 2.5 and ok["goal"] == 2.0 and ok["pass"] is True
    assert bad["pass"] is None and math.isnan(bad["ms"]) and bad["failure"] == "RuntimeError: boom"
    job = peer_blender._row("usd_job", 256, "cpu", 100.0, 60.0, "4.5", fixed_s=3.7, blender_fixed_s=1.9,
                            per_frame_ms=33.0, blender_per_frame_ms=89.0)
    assert job["pass"] is False
    text = peer_blender.format_rows([ok, bad, job])
    assert ">=2x" in text and " yes" in text and "usd_job N=256: failure: RuntimeError: boom" in text
    assert " NO" in text and "warpwater 3.70 s, Blender 1.90 s; the other frames 33.0 vs 89.0 ms each" in text
    runner.format_table([ok, bad, job])  # the generic table accepts the rows too


def _blender_ocean():
    spec = importlib.util.spec_from_file_location("blender_ocean", peer_blender.SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_blender_scene_and_timing_in_process(tmp_path):
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("optional baseline: bpy is not importable here (Blender needs its own interpreter)")
    bo = _blender_ocean()
    ob, mod = bo.build_ocean(64, 256.0, "full")
    res = bo.time_frames(ob, mod, 2)
    assert res["vertices"] == 65 * 65 and len(res["ms"]) == 2 and "foam" in res["attributes"]
    ob, mod = bo.build_ocean(64, 256.0, "displacement")
    assert not mod.use_normals and not mod.use_foam
    out = tmp_path / "b.usdc"
    assert bo.export_job(ob, mod, str(out), 3)["result"] == ["FINISHED"] and out.stat().st_size > 0
    with pytest.raises(ValueError, match="R\\^2"):
        bo.build_ocean(200, 256.0)  # not R^2


def test_blender_side_subprocess(tmp_path):
    """Through the interpreter the peer bench would use (skipped where none has bpy)."""
    exe, how = peer_blender.find_bpy_python()
    if exe is None:
        pytest.skip(f"optional baseline: {how}")
    res = peer_blender.blender_side(exe, "frames", 64, "full", 2)
    assert res["vertices"] == 65 * 65 and len(res["ms"]) == 2 and "foam" in res["attributes"]
    assert res["wall_s"] > 0 and np.all(np.asarray(res["ms"]) > 0)
    res = peer_blender.blender_side(exe, "job", 64, "displacement", 3, out=str(tmp_path / "b.usdc"))
    assert res["result"] == ["FINISHED"] and os.path.getsize(tmp_path / "b.usdc") > 0
