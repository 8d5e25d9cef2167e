"""simulate(write=...): only what is asked is computed and written, the rest of the stage is
the same; velocities round-trip; no BVH is built; the CLI names --write on bad input."""

import numpy as np
import pytest

pytest.importorskip("pxr")

import warpwater as ww  # noqa: E402
import warpwater.surface.surface as surface_mod  # noqa: E402
from warpwater.cli.main import main  # noqa: E402
from warpwater.core import WarpwaterError  # noqa: E402
from warpwater.io import read_water_frames  # noqa: E402
from warpwater.surface import WaterSurface  # noqa: E402
from warpwater.waves import LayeredWaves, SineWaves, SpectralOcean, Spectrum, WaveSet  # noqa: E402


def ocean_scene(seed=3, translate=None):
    ocean = SpectralOcean(Spectrum("jonswap", wind_speed=11.0, fetch=60_000.0), resolution=64,
                          patch_sizes=(90.0, 19.0), choppiness=0.8, seed=seed, foam_threshold=0.9)
    detail = SineWaves(WaveSet(wavelength=[3.0, 1.3], amplitude=[0.02, 0.01], direction=[10.0, 70.0]))
    m = None
    if translate is not None:
        m = np.eye(4)
        m[3, :3] = translate
    body = ww.WaterBody(LayeredWaves([ocean, detail]), size=(40.0, 30.0), resolution=(17, 13), local_to_world=m)
    return ww.Scene(water=[body])


def test_write_subsets_equal_the_default(tmp_path, monkeypatch):
    """Each write set gives the default run's points (and what else it asks) exactly, and only that;
    nothing builds a wp.Mesh on the way."""
    def no_bvh(*a, **k):
        raise AssertionError("simulate built a BVH")

    monkeypatch.setattr(surface_mod.wp, "Mesh", no_bvh)
    ref = read_water_frames(ww.simulate(ocean_scene(), tmp_path / "all.usda", frames=3, progress=False))
    assert ref.normals is not None and "foam" in ref.primvars and ref.velocities is None  # today's default
    for write in [("points",), ("points", "velocities"), ("normals",), ("points", "foam"),
                  ("points", "normals", "velocities", "foam")]:
        path = ww.simulate(ocean_scene(), tmp_path / f"{'_'.join(write)}.usdc", frames=3, progress=False, write=write)
        got = read_water_frames(path)
        np.testing.assert_array_equal(got.points, ref.points)
        assert (got.normals is not None) == ("normals" in write)
        if "normals" in write:
            np.testing.assert_array_equal(got.normals, ref.normals)
        assert ("foam" in got.primvars) == ("foam" in write)
        if "foam" in write:
            np.testing.assert_array_equal(got.primvars["foam"], ref.primvars["foam"])
        assert (got.velocities is not None) == ("velocities" in write)


def test_velocities_round_trip(tmp_path, rng):
    """Written velocities are the surface's (local frame, m/s), read back as written."""
    shift = rng.uniform(-5, 5, 3)
    scene = ocean_scene(seed=int(rng.integers(100)), translate=shift)
    fps = 24.0
    path = ww.simulate(scene, tmp_path / "v.usda", frames=3, fps=fps, progress=False, write="points,velocities")
    got = read_water_frames(path)
    body = ocean_scene(seed=scene.water[0].model.layers[0].seed, translate=shift).water[0]
    surf = WaterSurface(body.model, size=body.size, resolution=body.resolution, local_to_world=body.local_to_world,
                        device="cpu")
    for f in range(3):
        surf.update(f / fps)
        np.testing.assert_array_equal(got.velocities[f], surf.velocities.numpy())
        np.testing.assert_array_equal(got.points[f], surf.points.numpy())
    assert np.abs(got.velocities).max() > 0.05  # the water moves


@pytest.mark.parametrize("write", [(), ("points", "height"), "points;normals", 3])
def test_bad_write(tmp_path, write):
    with pytest.raises(WarpwaterError, match=r"^write must be a non-empty list of points, normals, velocities, foam"
                                             r"|^write must be names from"):
        ww.simulate(ocean_scene(), tmp_path / "o.usda", frames=1, progress=False, write=write)
    assert not (tmp_path / "o.usda").exists()


def test_cli_write(tmp_path, capsys):
    scene = tmp_path / "s.usda"
    ww.simulate(ocean_scene(), scene, frames=1, progress=False)
    out = tmp_path / "o.usda"
    assert main(["simulate", str(scene), "--out", str(out), "--frames", "2", "--quiet", "--write", "colour"]) == 2
    err = capsys.readouterr().err
    assert "--write must be a non-empty list of points, normals, velocities, foam" in err and "colour" in err
    assert not out.exists()
    assert main(["simulate", str(scene), "--out", str(out), "--frames", "2", "--quiet", "--write",
                 "points,velocities"]) == 0
    got = read_water_frames(str(out))
    assert got.normals is None and got.velocities.shape == (2, 17 * 13, 3) and not got.primvars


def test_velocities_match_finite_differences_of_points(tmp_path, rng):
    """The written velocities are the time derivative of the written points: the central
    difference (p(t + h) - p(t - h)) / 2h at 240 fps matches within its own error, truncation
    h^2 / 6 max |p'''| (|p'''| <= sum over modes of (|h0(k)| + |h0(-k)|) omega^3 (1 + lambda))
    plus the float32 rounding of the points, 2 u |p| / 2h (u = 2^-24)."""
    seed = int(rng.integers(100))
    ocean = SpectralOcean(Spectrum("jonswap", wind_speed=9.0, fetch=40_000.0), resolution=64, patch_sizes=(70.0,),
                          choppiness=0.7, seed=seed)
    scene = ww.Scene(water=[ww.WaterBody(ocean, size=(30.0, 20.0), resolution=(13, 9))])
    fps = 240.0
    got = read_water_frames(ww.simulate(scene, tmp_path / "fd.usdc", frames=5, fps=fps, start_time=3.0, progress=False,
                                        write=("points", "velocities")))
    h = 1.0 / fps
    fd = (got.points[2:].astype(np.float64) - got.points[:-2]) / (2 * h)
    vel = got.velocities[1:-1].astype(np.float64)
    h0 = np.hypot(*np.moveaxis(ocean.h0.numpy()[0].astype(np.float64), -1, 0))
    minus = (-np.arange(64)) % 64
    p3 = ((h0 + h0[minus][:, minus]) * ocean.omega.numpy()[0] ** 3).sum() * (1 + ocean.choppiness)
    bound = h * h / 6 * p3 + 2 * 2.0**-24 * np.abs(got.points).max() / (2 * h)
    err = np.abs(fd - vel).max()
    print("max |fd - v|", err, "bound", bound, "max |v|", np.abs(vel).max())
    assert err <= bound
    assert np.abs(vel).max() > 20 * bound  # the test resolves the velocities


def test_bodies_on_a_points_only_ocean_float_as_before(tmp_path):
    """Floating bodies require what they read of the shared ocean (the union with the surface's
    points-only request): their poses equal the default run's bit for bit, and so do the points."""
    def scene():
        return ww.scene.default_scene(resolution=17, size=60.0, ocean_resolution=64)

    ref_path = ww.simulate(scene(), tmp_path / "ref.usda", frames=4, progress=False)
    got_path = ww.simulate(scene(), tmp_path / "pts.usda", frames=4, progress=False, write="points")
    ref, got = ww.load_scene(ref_path), ww.load_scene(got_path)
    assert ref.body_tracks and set(got.body_tracks) == set(ref.body_tracks)
    moved = False
    for path, (times, pos, quat) in ref.body_tracks.items():
        g_times, g_pos, g_quat = got.body_tracks[path]
        np.testing.assert_array_equal(g_times, times)
        np.testing.assert_array_equal(g_pos, pos, err_msg=path)
        np.testing.assert_array_equal(g_quat, quat, err_msg=path)
        moved |= bool(np.abs(pos - pos[0]).max() > 1e-4)
    assert moved
    np.testing.assert_array_equal(read_water_frames(got_path).points, read_water_frames(ref_path).points)
    assert read_water_frames(got_path).normals is None
