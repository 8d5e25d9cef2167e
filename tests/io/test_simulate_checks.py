"""simulate's refusals and notes: parameters named with their range, the authoring file kept,
the stage's memory estimated before any work, bodies that fall or sink named."""

import os
import re
import warnings

import numpy as np
import pytest

pytest.importorskip("pxr")

import warpwater as ww  # noqa: E402
from warpwater.bodies import BodySpec  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.io.usd_write import frame_bytes  # noqa: E402
from warpwater.waves import FlatWater  # noqa: E402

LAKE = os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets", "lake_gerstner.usda")


def _scene(**kwargs):
    return ww.Scene(water=[ww.WaterBody(FlatWater(), size=(10.0, 10.0), resolution=(3, 3))], **kwargs)


@pytest.mark.parametrize("fps", [1e-300, 0.0, -24.0, float("nan"), float("inf"), 1e300, "fast"])
def test_fps_out_of_range_names_fps_and_the_range(tmp_path, fps):
    out = tmp_path / "o.usda"
    with pytest.raises(WarpwaterError, match=r"^fps must be a frame rate in \[0\.001, 1e\+06\]"):
        ww.simulate(_scene(), out, frames=2, fps=fps, progress=False)
    assert not out.exists()


def test_scene_fps_is_named_as_the_scenes(tmp_path):
    with pytest.raises(WarpwaterError, match=re.escape("fps (the scene's timeCodesPerSecond) must be")):
        ww.simulate(_scene(fps=1e-300), tmp_path / "o.usda", frames=2, progress=False)


@pytest.mark.parametrize("frames", [0, -1, 100_001, 10**30, 2.5, "many"])
def test_frames_out_of_range_names_frames(tmp_path, frames):
    with pytest.raises(WarpwaterError, match=r"^frames must be an integer( in \[1, 100000\])?"):
        ww.simulate(_scene(), tmp_path / "o.usda", frames=frames, progress=False)


@pytest.mark.parametrize("start", [float("nan"), float("inf"), -float("inf")])
def test_start_time_must_be_finite(tmp_path, start):
    with pytest.raises(WarpwaterError, match=r"^start_time must be finite"):
        ww.simulate(_scene(), tmp_path / "o.usda", frames=2, start_time=start, progress=False)


@pytest.mark.parametrize("start,fps", [(1e300, 24.0), (1e12, 24.0), (1.7e9, 1e6)])
def test_start_time_must_resolve_the_frames(tmp_path, start, fps):
    """Unix time at 24 fps is fine; where float64 cannot tell frames apart to 1/1000 it is refused."""
    with pytest.raises(WarpwaterError, match=r"^start_time must be within \+-.* s at fps = .*over 1/1000 of a frame"):
        ww.simulate(_scene(), tmp_path / "o.usda", frames=2, fps=fps, start_time=start, progress=False)
    ww.simulate(_scene(), tmp_path / "o.usda", frames=2, fps=24.0, start_time=1.7e9, progress=False)


def test_the_authoring_file_is_not_overwritten_unless_asked(tmp_path):
    src = tmp_path / "lake.usda"
    src.write_bytes(open(LAKE, "rb").read())
    before = src.read_bytes()
    scene = ww.scene.with_overrides(ww.load_scene(src), resolution=5)
    link = tmp_path / "link.usda"
    os.symlink(src, link)
    for out in (src, link, tmp_path / "." / "lake.usda"):  # the same file by any name
        with pytest.raises(WarpwaterError, match="is the scene's own file.*overwrite=True"):
            ww.simulate(scene, out, frames=2, progress=False)
        assert src.read_bytes() == before
    ww.simulate(scene, src, frames=2, progress=False, overwrite=True)
    assert ww.io.read_water_frames(str(src)).points.shape[0] == 2


def test_stage_memory_is_estimated_before_any_work(tmp_path, monkeypatch):
    """With 1 MB free, 9 x 9 vertices x 1000 frames (~6 MB held) is refused naming frames."""
    import warpwater.core as core

    monkeypatch.setattr(core, "_available_bytes", lambda device=None: 1_000_000)
    scene = ww.Scene(water=[ww.WaterBody(FlatWater(), size=(10.0, 10.0), resolution=(9, 9))])
    assert 1000 * frame_bytes(81) > core.MEMORY_HEADROOM * 1e6  # the request is really too big
    out = tmp_path / "o.usda"
    with pytest.raises(WarpwaterError, match=r"^frames: needs about .* held in the USD stage.*choose a smaller frames"):
        ww.simulate(scene, out, frames=1000, progress=False)
    assert not out.exists() and os.listdir(tmp_path) == []
    ww.simulate(scene, out, frames=10, progress=False)  # 10 frames fit in 1 MB


def test_frame_bytes_bounds_the_measured_stage(tmp_path):
    """The estimate is at least what the in-memory layer holds (process RSS growth while writing)."""
    from warpwater.io import StageWriter

    def rss():
        with open("/proc/self/status") as f:
            return next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmRSS"))

    n, frames = 129 * 129, 120
    w = StageWriter(tmp_path / "m.usdc")
    w.add_water("/World/Water", np.zeros((1, 3), np.int32), np.zeros((n, 2)), {}, "flat")
    rng = np.random.default_rng(0)
    pts, nrm = rng.random((n, 3), np.float32), rng.random((n, 3), np.float32)
    r0 = rss()
    for f in range(frames):
        w.write_water_frame("/World/Water", f, pts + f, nrm)
    held = rss() - r0
    # (a lower bound would hinge on the allocator reusing freed memory; 24.3 B/vertex measured vs 26 estimated)
    assert held <= frames * frame_bytes(n), (held / frames / n, "bytes per vertex per frame")


def test_bodies_that_fall_or_sink_are_named(tmp_path):
    bodies = [BodySpec("box", density=500.0, half_extents=(0.5, 0.5, 0.5), position=(0.0, 0.0, 0.0), name="Floats"),
              BodySpec("box", density=1500.0, half_extents=(0.4, 0.4, 0.4), position=(1.0, -0.5, 0.0), name="Anchor"),
              BodySpec("sphere", density=300.0, radius=0.3, position=(50.0, 1.0, 0.0), name="Stray")]
    scene = _scene(bodies=bodies, fps=10.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = ww.simulate(scene, tmp_path / "b.usda", frames=5, progress=False)
    notes = [str(w.message) for w in caught]
    assert len(notes) == 2, notes
    assert re.search(r"body Anchor is denser than the water \(1500 > 1000 kg/m\^3\): it sinks.*no sea floor", notes[0])
    assert re.search(r"body Stray at \(x, z\) = \(50, 0\) m is over no water .*falls under gravity", notes[1])
    from warpwater.io.usd_physics import read_body_frames

    _, pos, _ = read_body_frames(out, "/World/Bodies/Stray")
    h, n = 0.1 / 4, 4 * np.arange(5)  # free fall: y_N = y_0 - g h^2 N (N + 1) / 2 (4 substeps per frame)
    np.testing.assert_allclose(pos[:, 1], 1.0 - 9.81 * h * h * n * (n + 1) / 2, rtol=0, atol=1e-5)
    np.testing.assert_allclose(pos[:, [0, 2]], [[50.0, 0.0]] * 5, rtol=0, atol=1e-6)


def test_bodies_float_on_a_moved_and_raised_water_prim(tmp_path):
    """A grid water prim moved by its transform (x + 40 m, raised 3 m): its footprint and its
    level move with it, so a body over it floats at the raised level and one over its old place
    falls. Equilibrium of a density-500 box of half height 0.3 m: draft 0.3 m, centre at level."""
    m = np.eye(4)
    m[3, :3] = (40.0, 3.0, 0.0)
    water = ww.WaterBody(FlatWater(), size=(10.0, 10.0), resolution=(5, 5), local_to_world=m)
    bodies = [BodySpec("box", density=500.0, half_extents=(0.3, 0.3, 0.3), position=(40.0, 3.0, 0.0), name="Raft"),
              BodySpec("box", density=500.0, half_extents=(0.3, 0.3, 0.3), position=(0.0, 0.0, 0.0), name="Old")]
    scene = ww.Scene(water=[water], bodies=bodies, fps=10.0)
    assert ww.scene.water_index_for(scene, (40.0, 3.0, 0.0)) == 0
    assert ww.scene.water_index_for(scene, (0.0, 0.0, 0.0)) is None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = ww.simulate(scene, tmp_path / "moved.usda", frames=20, progress=False)
    from warpwater.io.usd_physics import read_body_frames

    _, raft, _ = read_body_frames(out, "/World/Bodies/Raft")
    _, old, _ = read_body_frames(out, "/World/Bodies/Old")
    np.testing.assert_allclose(raft[:, 1], 3.0, atol=1e-4)  # starts at equilibrium on the raised water
    assert old[-1, 1] < -1.0  # over no water: it falls
