"""The planner: the documented choices for a pond and an ocean with a boat, cost ordering over
a set of scenes, and the chosen configuration's error, measured by running the chosen wave
model against the float64 reference at a tiny size, meets the bound it was given."""

import argparse
import math
import os

import numpy as np
import pytest

from warpwater.bench import reference as ref
from warpwater.bench.tables import build_table, load_table
from warpwater.core import WarpwaterError
from warpwater.plan import REFLECTIONS, SceneNeeds, Plan, add_plan_parser, cmd_plan, plan, plan_scene

ASSETS = os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets")
POND = SceneNeeds(extent=30.0, camera_distance=12.0, fov=60.0, wind_speed=2.0)
LAKE = SceneNeeds(extent=300.0, camera_distance=30.0, fov=60.0, wind_speed=6.0)
OCEAN = SceneNeeds(extent=5000.0, camera_distance=40.0, fov=60.0, wind_speed=12.0, bodies=1, reflect_dynamic=True)


def test_pond_gets_sines_and_cubemap():
    p = plan(POND)
    assert p.wave_model == "sines" and p.reflection == "cubemap" and p.reflection_available
    assert p.wave_count >= 2 and p.meets_error
    assert "sines" in p.explain() and "cubemap" in p.explain()


def test_ocean_with_a_boat_gets_cascaded_fft_and_hybrid():
    p = plan(OCEAN)
    assert p.wave_model == "spectral" and p.cascades >= 2 and p.reflection == "hybrid"
    assert p.fft_resolution in (64, 128, 256, 512) and p.body_samples_per_axis >= 1
    assert list(p.patch_sizes) == sorted(p.patch_sizes, reverse=True)
    assert "hybrid" in p.explain() and "cascades" in p.explain()
    rejected = {c["model"]: c for c in p.candidates}
    assert not rejected["gerstner"]["valid"] and not rejected["sines"]["valid"]


def test_simpler_scene_is_cheaper():
    costs = [plan(n).total_ms for n in (SceneNeeds(extent=30.0, wind_speed=0.0), POND, LAKE, OCEAN)]
    assert costs == sorted(costs) and costs[0] < costs[-1], costs
    # more bodies, or a tighter error on them, never cost less
    a = plan(SceneNeeds(extent=300.0, wind_speed=6.0, bodies=4, error=1e-2))
    b = plan(SceneNeeds(extent=300.0, wind_speed=6.0, bodies=40, error=1e-3))
    assert b.total_ms > a.total_ms and b.body_samples_per_axis > a.body_samples_per_axis


def measured_error(p: Plan, rng) -> float:
    """Run the chosen model at a tiny size against float64 (module docstring): analytic models at
    random points near the water's farthest distance from the origin, relative to sum A; the
    spectral ocean's height map (N <= 64) at random texels against the direct sum over every
    mode, plus its periodic lookup at that distance."""
    model = p.build_model(seed=int(rng.integers(1000)))
    d = p.needs.extent / math.sqrt(2) if p.needs.origin_distance is None else p.needs.origin_distance
    xz = rng.uniform(-10, 10, (256, 2)) + np.array([d, 0.0]) / math.sqrt(1.0)
    if p.wave_model == "flat":
        return 0.0
    if p.wave_model == "sines":
        got = model.evaluate(xz, 1.7, device="cpu").numpy()["displacement"][:, 1]
        return float(np.abs(got - ref.sines_height(model.waves, xz, 1.7)).max() / model.waves.amplitude.sum())
    if p.wave_model == "gerstner":
        got = model.evaluate(xz, 1.7, device="cpu").numpy()["displacement"]
        want = ref.gerstner_points(model.waves, xz, 1.7)
        want[:, 0] -= xz[:, 0]
        want[:, 2] -= xz[:, 1]
        return float(np.abs(got - want).max() / model.waves.amplitude.sum())
    from warpwater.waves import SpectralOcean

    small = SpectralOcean(model.spectrum, resolution=64, patch_sizes=model.patch_sizes, seed=model.seed,
                          device="cpu")
    small.update(1.7)
    h0 = small.h0.numpy()
    om = small.omega.numpy().astype(np.float64)
    disp = small.params("cpu").displacement.numpy()
    err = 0.0
    for c, patch in enumerate(small.patch_sizes):
        sel = rng.integers(0, 64, (32, 2))
        want = ref.ocean_direct_sum((h0[c, ..., 0] + 1j * h0[c, ..., 1]).astype(np.complex128), om[c], patch,
                                    sel * patch / 64, 1.7)["height"]
        err = max(err, float(np.abs(disp[c, sel[:, 0], sel[:, 1], 1] - want).max() / np.abs(want).max()))
    one = SpectralOcean(model.spectrum, resolution=64, patch_sizes=model.patch_sizes[:1], choppiness=0.0,
                        seed=model.seed, device="cpu")
    one.update(1.7)
    u = rng.uniform(-10, 10, (256, 2))
    L = one.patch_sizes[0]
    shift = np.array([np.round(d / L) * L, 0.0])
    a = one.evaluate(u, 1.7, device="cpu").numpy()["displacement"][:, 1]
    b = one.evaluate(u + shift, 1.7, device="cpu").numpy()["displacement"][:, 1]
    return err + float(np.abs(a - b).max() / np.abs(a).max())


@pytest.mark.parametrize("needs", [POND, LAKE, OCEAN, SceneNeeds(extent=120.0, wind_speed=5.0, origin_distance=9000.0)],
                         ids=["pond", "lake", "ocean", "far_lake"])
def test_chosen_configuration_meets_its_error_bound(needs, rng):
    bound = float(rng.choice([1e-2, 3e-3, 1e-3]))
    p = plan(SceneNeeds(**{**needs.__dict__, "error": bound}))
    assert p.meets_error, p.explain()
    got = measured_error(p, rng)
    print(f"{p.wave_model}: measured {got:.2e}, planned {p.error:.2e}, bound {bound:.0e}")
    assert got <= bound


def test_unmeetable_bounds_are_reported():
    far = plan(SceneNeeds(extent=100.0, wind_speed=5.0, origin_distance=1e4, error=1e-6))
    assert not far.meets_error and "float32" in far.explain()
    tight = plan(SceneNeeds(extent=5000.0, wind_speed=12.0, budget_ms=0.01))
    assert not tight.meets_budget and "NOT met" in tight.explain()
    fits = plan(SceneNeeds(extent=5000.0, wind_speed=12.0, budget_ms=plan(OCEAN).total_ms * 0.6))
    assert fits.grid_resolution < plan(OCEAN).grid_resolution


def test_bad_needs():
    for kw, msg in ((dict(extent=-1.0), "extent"), (dict(fov=0.0), "fov"), (dict(device="tpu"), "device"),
                    (dict(error=0.0), "error"), (dict(bodies=-1), "bodies"), (dict(water_depth=0.0), "water_depth")):
        with pytest.raises(WarpwaterError, match=msg):
            plan(SceneNeeds(**kw))


def test_table_round_trip(tmp_path):
    """The shipped table loads; a table fitted from bench rows has the planner's keys."""
    t = load_table("cpu")
    assert t["waves"]["sines"]["ms_per_point_wave"] > 0 and t["ocean"]["ms_per_cascade_n2logn"] > 0
    gpu = load_table("gpu")
    assert gpu["meta"]["path"].endswith("gpu.json") and not gpu["meta"]["stand_in"]
    assert "H100" in gpu["meta"]["device_name"] and gpu["render"]["refl_hybrid"]["ms_per_mpix"] > 0
    rows = [{"area": "waves", "case": "sines", "quality": q, "size": 1000, "ms": 0.1 + 1e-5 * 1000 * q,
             "error": 1e-6} for q in (4, 16)]
    fitted = build_table(rows)
    assert fitted["waves"]["sines"]["ms_per_point_wave"] == pytest.approx(1e-5)
    with pytest.raises(WarpwaterError, match="cannot be read"):
        load_table(str(tmp_path / "missing.json"))


def test_table_from_rows_of_another_device(tmp_path):
    """``--rows`` from a GPU machine, fitted on this one: the rows' device in the meta, the
    stability sections measured here (``--measure-on cpu``, recorded), the lookup estimated; the
    render section fits ms = c0 + c1 Mpx per pass with the ray-traced frame as ``refl_raytrace``."""
    import json

    from warpwater.bench.tables import main as tables_main

    rows = [{"area": "waves", "case": "sines", "quality": q, "size": 1 << 20, "ms": 0.05 + 5e-9 * (1 << 20) * q,
             "error": 1e-6} for q in (4, 16)]
    for w, h in ((320, 180), (1920, 1080)):
        mpix = w * h / 1e6
        rows.append({"area": "render", "case": "refl_planar", "width": w, "height": h, "size": w * h,
                     "quality": w, "ms": 0.1 + 0.2 * mpix, "baseline_ms": 1.0 + 2.0 * mpix, "error": 1e-4,
                     "fallback_fraction": 0.0})
    src = tmp_path / "gpu_rows.json"
    src.write_text(json.dumps(rows + [{"meta": {"device": "cuda:0", "device_name": "a GPU"}}]))
    out = tmp_path / "gpu.json"
    tables_main(["--rows", str(src), "--device", "cuda:0", "--measure-on", "cpu", "--out", str(out)])
    t = json.loads(out.read_text())
    assert t["meta"]["device"] == "cuda:0" and t["meta"]["stability_device"] == "cpu"
    assert t["ocean"].get("lookup_estimated") and t["stability"]
    assert t["render"]["refl_planar"]["c0_ms"] == pytest.approx(0.1, rel=1e-6)
    assert t["render"]["refl_planar"]["ms_per_mpix"] == pytest.approx(0.2, rel=1e-6)
    assert t["render"]["refl_raytrace"]["ms_per_mpix"] == pytest.approx(2.0, rel=1e-6)
    assert plan(SceneNeeds(wind_speed=1.0, extent=20.0, reflect_dynamic=True), t).reflection == "planar"


def test_plan_scene_and_cli(capsys):
    pytest.importorskip("pxr")
    pond = plan_scene(os.path.join(ASSETS, "pond_sines.usda"))
    hull = plan_scene(os.path.join(ASSETS, "hull_sea.usda"), budget_ms=50.0)
    assert pond.wave_model == "sines" and pond.reflection == "cubemap"
    assert hull.wave_model == "spectral" and hull.cascades >= 2 and hull.reflection == "hybrid"
    assert hull.needs.bodies >= 1 and pond.total_ms < hull.total_ms
    parser = argparse.ArgumentParser()
    add_plan_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["plan", os.path.join(ASSETS, "hull_sea.usda"), "--budget-ms", "20", "--error", "1e-3"])
    assert cmd_plan(args) == 0
    out = capsys.readouterr().out
    assert "spectral" in out and "budget 20 ms" in out
    assert set(REFLECTIONS) == {"cubemap", "ssr", "planar", "hybrid", "raytrace"}


def test_reflection_and_caustics_rules():
    """A shallow pool with a swimmer: planar mirror and floor caustics (texture on the CPU, ray
    traced on a GPU); off-screen objects on a wavy sea: ray tracing; the deep sea: no caustics."""
    pool = dict(extent=20.0, camera_distance=8.0, wind_speed=1.0, water_depth=1.5, reflect_dynamic=True)
    cpu, gpu = plan(SceneNeeds(**pool)), plan(SceneNeeds(**pool, device="gpu"))
    assert cpu.reflection == gpu.reflection == "planar"
    assert cpu.caustics == "texture" and gpu.caustics == "raytrace"
    sea = plan(SceneNeeds(extent=2000.0, wind_speed=8.0, reflect_offscreen=True))
    assert sea.reflection == "raytrace" and sea.caustics == "none"
    for p in (cpu, gpu, sea):
        assert p.reflection in REFLECTIONS and isinstance(p.reflection_available, bool)


def test_reflection_choice_follows_the_measured_costs():
    """The shipped table measures every reflection pass; the planner reports the chosen pass's cost
    at the image size and, among the capable passes, takes the cheapest: making the planar pass
    dearer than hybrid in a copy of the table flips a calm pool with a swimmer to hybrid, and an SSR
    that (in the copy) never fell back becomes a candidate that wins on cost."""
    import copy

    table = load_table("cpu")
    render = table["render"]
    for case in ("refl_cubemap", "refl_planar", "refl_ssr", "refl_hybrid", "refl_raytrace"):
        assert render[case]["ms_per_mpix"] > 0
    assert render["refl_ssr"]["fallback_fraction"] > 0.1  # the bench scene: much sky around
    pool = SceneNeeds(extent=20.0, camera_distance=8.0, wind_speed=1.0, reflect_dynamic=True, image_width=640)
    p = plan(pool, table)
    w, h = 640, 360
    row = render["refl_planar"]
    assert p.reflection == "planar"
    assert p.render_ms["reflection"] == pytest.approx(row["c0_ms"] + row["ms_per_mpix"] * w * h / 1e6)
    assert "render passes at 640 x 360" in p.explain()
    dear = copy.deepcopy(table)
    dear["render"]["refl_planar"]["ms_per_mpix"] = 10 * render["refl_hybrid"]["ms_per_mpix"]
    assert plan(pool, dear).reflection == "hybrid"
    clean_ssr = copy.deepcopy(dear)
    clean_ssr["render"]["refl_ssr"]["fallback_fraction"] = 0.0
    clean_ssr["render"]["refl_ssr"]["ms_per_mpix"] = 0.5 * render["refl_hybrid"]["ms_per_mpix"]
    assert plan(pool, clean_ssr).reflection == "ssr"
