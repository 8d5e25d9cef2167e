"""The viewer's parts: the water shading kernel against a float64 reference, the GLB packing,
frame-by-frame stage reading against the stage's samples, and the command's bad-input answers."""

import os
import socket
import sys

import numpy as np

from warpwater.cli.main import main
from warpwater.view import glb
from warpwater.view.water_mesh import FOAM_COLOR, WATER_COLOR, WaterShader

from .conftest import ROOT


def random_transform(rng):
    """A row-vector local_to_world: rotation (QR of a random matrix) times a scale, plus a shift."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3] = (q * rng.uniform(0.5, 2.0)).T
    m[3, :3] = rng.uniform(-50, 50, 3)
    return m


def test_shade_water_matches_float64(device, rng):
    n = 257
    pts = rng.uniform(-100, 100, (n, 3)).astype(np.float32)
    nrm = rng.normal(size=(n, 3)).astype(np.float32)
    foam = rng.uniform(-0.5, 1.5, n).astype(np.float32)  # clamped to [0, 1]
    m = random_transform(rng)
    sh = WaterShader(n, m, device=device)
    p, nn, c = sh.shade(pts, nrm, foam)
    p_ref = pts.astype(np.float64) @ m[:3, :3] + m[3, :3]
    n_ref = nrm.astype(np.float64) @ np.linalg.inv(m[:3, :3]).T
    n_ref /= np.linalg.norm(n_ref, axis=1, keepdims=True)
    f = np.clip(foam, 0, 1)[:, None]
    c_ref = np.round(255 * ((1 - f) * np.array(WATER_COLOR) + f * np.array(FOAM_COLOR)))
    # float32 products of |p| <= 100, |M| <= 2 plus |T| <= 50: ~1e-5 m; 1e-3 m leaves margin
    np.testing.assert_allclose(p, p_ref, atol=1e-3)
    np.testing.assert_array_equal(sh.bounds[0], p.min(axis=0))  # the chunked bounds are exact
    np.testing.assert_array_equal(sh.bounds[1], p.max(axis=0))
    np.testing.assert_allclose(nn, n_ref, atol=1e-5)  # unit vectors, float32 round-off ~1e-7
    # 8-bit colours: the float32 blend may round the other way at a half step
    assert np.abs(c[:, :3].astype(int) - c_ref).max() <= 1 and (c[:, 3] == 255).all()


def test_shade_water_without_normals_or_foam(device):
    p, n, c = WaterShader(4, None, device=device).shade(np.ones((4, 3), np.float32))
    assert n is None and (c[:, :3] == np.round(255 * np.array(WATER_COLOR))).all()
    np.testing.assert_array_equal(p, np.ones((4, 3)))


def test_glb_round_trip(rng):
    faces = rng.integers(0, 50, (31, 3))
    pts = rng.normal(size=(50, 3)).astype(np.float32)
    nrm = rng.normal(size=(50, 3)).astype(np.float32)
    col = rng.integers(0, 256, (50, 4)).astype(np.uint8)
    data = glb.GlbMesh(faces).encode(pts, nrm, col)
    assert len(data) % 4 == 0
    doc, binary = glb.decode(data)
    prim = doc["meshes"][0]["primitives"][0]
    np.testing.assert_array_equal(glb.accessor_array(doc, binary, prim["attributes"]["POSITION"]), pts)
    np.testing.assert_array_equal(glb.accessor_array(doc, binary, prim["attributes"]["NORMAL"]), nrm)
    np.testing.assert_array_equal(glb.accessor_array(doc, binary, prim["attributes"]["COLOR_0"]), col)
    np.testing.assert_array_equal(glb.accessor_array(doc, binary, prim["indices"]).reshape(-1, 3), faces)
    acc = doc["accessors"][prim["attributes"]["POSITION"]]
    np.testing.assert_array_equal(acc["min"], pts.min(0))
    np.testing.assert_array_equal(acc["max"], pts.max(0))
    for v in doc["bufferViews"]:
        assert v["byteOffset"] % 4 == 0


def test_stage_stream_reads_one_frame_as_the_samples_interpolate(small_stage, rng):
    from warpwater.io.usd_frames import read_water_frames
    from warpwater.io.usd_physics import read_body_frames
    from warpwater.view.stage_stream import StageStream

    s = StageStream(small_stage)
    ref = read_water_frames(small_stage)
    assert (s.start, s.end) == (0.0, 7 / 24)
    for code in [0.0, 7.0, *rng.uniform(0, 7, 3)]:
        fr = s.frame(code / 24)
        a, w = int(min(np.floor(code), 6)), code - min(np.floor(code), 6)
        p_ref = (1 - w) * ref.points[a].astype(np.float64) + w * ref.points[a + 1]
        np.testing.assert_allclose(fr.water[0][0], p_ref, atol=1e-5)  # float32 lerp of |p| <= 61 m: ~1e-5
        n_ref = (1 - w) * ref.normals[a].astype(np.float64) + w * ref.normals[a + 1]
        np.testing.assert_allclose(fr.water[0][1], n_ref, atol=1e-6)
        times, pos, _ = read_body_frames(small_stage, s.scene.bodies[0].prim_path)
        np.testing.assert_allclose(fr.body_poses[0, :3], (1 - w) * pos[a] + w * pos[a + 1], atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(fr.body_poses[:, 3:], axis=1), 1.0, atol=1e-12)
    assert len(s.bodies) == 5 and s.camera is not None and s.water[0].faces.shape == (2 * 31 * 31, 3)


def run_view(capsys, *args):
    code = main(["view", *map(os.fspath, args)])
    err = capsys.readouterr().err
    return code, err


def test_view_bad_input(tmp_path, capsys):
    code, err = run_view(capsys, tmp_path / "missing.usda")
    assert code == 2 and "does not exist" in err and len(err.strip().splitlines()) <= 2
    bad = tmp_path / "corrupt.usda"
    bad.write_text("#usda 1.0\n(\n  this is not usd\n")
    code, err = run_view(capsys, bad)
    assert code == 2 and "could not be read" in err, err
    dry = tmp_path / "dry.usda"
    dry.write_text('#usda 1.0\n(\n metersPerUnit = 1\n upAxis = "Y"\n)\ndef Xform "World" {}\n')
    code, err = run_view(capsys, dry)
    assert code == 2 and "no water prim" in err, err
    code, err = run_view(capsys, os.path.join(ROOT, "usd_assets", "pond_sines.usda"))  # not simulated
    assert code == 2 and "--live" in err and "simulate" in err, err
    code, err = run_view(capsys, tmp_path / "missing.usda", "--port", "70000")
    assert code == 2 and "--port" in err, err


def test_view_warns_about_a_non_local_host(tmp_path, capsys):
    code, err = run_view(capsys, tmp_path / "missing.usda", "--host", "0.0.0.0")
    assert "warning: --host 0.0.0.0" in err and "other machines" in err and code == 2


def test_view_without_viser_says_how_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "viser", None)  # `import viser` raises ImportError
    code, err = run_view(capsys, tmp_path / "missing.usda")
    assert code == 2 and 'pip install "warpwater[view]"' in err, err


def test_pick_port_moves_past_a_busy_port():
    from warpwater.view.cli import pick_port

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        busy = s.getsockname()[1]
        free = pick_port("127.0.0.1", busy)
    assert free != busy and busy < free <= busy + 100


def test_stage_stream_moves_time_sampled_scenery(tmp_path, rng):
    """The boat of boat_bay (a followed hull, written as time-sampled points) follows its samples."""
    import warpwater as ww
    from warpwater.view.stage_stream import StageStream

    scene = ww.scene.with_overrides(ww.load_scene(os.path.join(ROOT, "usd_assets", "boat_bay.usda")), resolution=16)
    path = ww.simulate(scene, tmp_path / "boat.usdc", frames=4, progress=False)
    s = StageStream(path)
    (index, moving), = s.moving
    mesh = s.scene.meshes[index]
    code = float(rng.uniform(0, 3))
    a, w = int(np.floor(code)), code - np.floor(code)
    local = (1 - w) * mesh.point_samples[a].astype(np.float64) + w * mesh.point_samples[a + 1]
    m = np.asarray(mesh.local_to_world, np.float64)
    (i, pts), = s.frame(code / s.tcps).scenery
    # float32 lerp and transform of points within ~50 m of the origin: ~1e-5 m; 1e-4 m margin
    assert i == index and np.abs(pts - (local @ m[:3, :3] + m[3, :3])).max() < 1e-4
    assert np.abs(s.frame(s.end).scenery[0][1] - s.frame(s.start).scenery[0][1]).max() > 0.1  # the boat moved
