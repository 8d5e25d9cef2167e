"""The planner's rules (warpwater/plan.py docstring), tested on synthetic cost/error tables with
random figures, not on the shipped tables (refitted each session): the wave model is the cheapest
one whose rule admits the scene, the reflection pass the cheapest capable one, body samples the
fewest that meet the bound, costs grow with what the scene asks, a missed budget or error bound is
reported. The shipped tables must obey the same rules, and the configuration chosen from them
meets its error bound when run against the float64 reference."""

import argparse
import copy
import json
import math
import os

import numpy as np
import pytest

from warpwater.bench import reference as ref
from warpwater.bench.tables import build_table, load_table
from warpwater.core import WarpwaterError
from warpwater.cli.parsers import add_plan_parser
from warpwater.cli.plan_command import cmd_plan
from warpwater.plan import CALM_WIND, REFLECTIONS, SSR_MAX_FALLBACK, STILL_WIND, WHITECAP_WIND, Plan, SceneNeeds, plan
from warpwater.plan_from_scene import plan_scene

ASSETS = os.path.join(os.path.dirname(__file__), "..", "..", "usd_assets")
POND = SceneNeeds(extent=30.0, camera_distance=12.0, fov=60.0, wind_speed=2.0)
LAKE = SceneNeeds(extent=300.0, camera_distance=30.0, fov=60.0, wind_speed=6.0)
OCEAN = SceneNeeds(extent=5000.0, camera_distance=40.0, fov=60.0, wind_speed=12.0, bodies=1, reflect_dynamic=True)
REFL_CASES = {"cubemap": "refl_cubemap", "planar": "refl_planar", "ssr": "refl_ssr", "hybrid": "refl_hybrid",
              "raytrace": "refl_raytrace"}


def log_uniform(rng, lo, hi):
    return float(np.exp(rng.uniform(math.log(lo), math.log(hi))))


def synthetic_table(rng) -> dict:
    """A planner table in the shipped schema (warpwater.bench.tables) with random costs spanning
    several decades, float32-like errors growing with the distance from the origin, and body
    sample errors falling with the samples per axis."""
    def cost():
        return {"c0_ms": log_uniform(rng, 1e-3, 1.0)}

    waves = {case: cost() | {"ms_per_point_wave": log_uniform(rng, 1e-8, 1e-4), "error": log_uniform(rng, 1e-7, 1e-4),
                             "max_waves": 64} for case in ("sines", "sines_sharp_warp", "gerstner")}
    ocean = cost() | {"ms_per_cascade_n2logn": log_uniform(rng, 1e-8, 1e-4),
                      "ms_per_point_cascade": log_uniform(rng, 1e-8, 1e-4), "error": log_uniform(rng, 1e-8, 1e-5)}
    render = {REFL_CASES[m]: cost() | {"ms_per_mpix": log_uniform(rng, 0.1, 300.0), "error": log_uniform(rng, 1e-5, 1e-2),
                                       "fallback_fraction": 0.0} for m in REFLECTIONS}
    render["refl_ssr"]["fallback_fraction"] = float(rng.uniform(0.0, 2 * SSR_MAX_FALLBACK))
    render["caustics_raytrace"] = {"ms": log_uniform(rng, 0.1, 10.0)}
    d = np.array([0.0, 10.0, 100.0, 1e3, 1e4, 1e5])
    eps = log_uniform(rng, 1e-8, 1e-6)
    far = [[float(x), eps * (1 + x / 3), eps * (1 + x / 5), eps * (1 + x / 2)] for x in d]
    e1 = log_uniform(rng, 1e-3, 3e-2)
    body = [[n, n ** 3, e1 / n ** 2] for n in range(1, 9)]
    return {"version": 1, "meta": {"path": "synthetic", "device": "cpu"}, "waves": waves, "ocean": ocean,
            "bodies": cost() | {"ms_per_sample": log_uniform(rng, 1e-6, 1e-2)}, "render": render,
            "stability": {"far_precision": {"columns": ["distance", "sines", "gerstner", "fft"], "rows": far},
                          "body_sample_error": {"columns": ["per_axis", "samples", "error"], "rows": body}}}


def random_needs(rng, **kw) -> SceneNeeds:
    w = int(rng.choice([320, 640, 1280, 1920]))
    base = dict(extent=log_uniform(rng, 5.0, 1e4), camera_distance=log_uniform(rng, 2.0, 200.0),
                fov=float(rng.uniform(30, 100)), wind_speed=float(rng.choice([0.2, 1.0, 3.0, 5.0, 9.0, 14.0, 25.0])),
                reflect_offscreen=bool(rng.random() < 0.3), reflect_dynamic=bool(rng.random() < 0.5),
                bodies=int(rng.choice([0, 1, 10])), image_width=w, water_depth=float(rng.choice([1.0, 5.0, math.inf])))
    return SceneNeeds(**(base | kw))


def tables(rng, count=12):
    """Synthetic tables plus the shipped CPU and GPU tables: every rule holds for each."""
    return [synthetic_table(rng) for _ in range(count)] + [load_table("cpu"), load_table("gpu")]


# --------------------------------------------------------------------------------------------
# the rules


def wave_rule_admits(model: str, u: float, candidate: dict, table) -> bool:
    """The wind bands of the module docstring (a model without a measured cost is never admitted)."""
    if not math.isfinite(candidate["ms"]):
        return False
    return {"flat": u < STILL_WIND, "sines": STILL_WIND <= u < CALM_WIND,
            "gerstner": CALM_WIND <= u < WHITECAP_WIND, "spectral": u >= CALM_WIND}[model]


def test_wave_model_is_the_cheapest_the_rules_admit(rng):
    for table in tables(rng):
        for _ in range(8):
            needs = random_needs(rng)
            p = plan(needs, table)
            by = {c["model"]: c for c in p.candidates}
            # gerstner also needs no more waves than benchmarked (refused: its reason says "exceed")
            admitted = {m for m, c in by.items() if wave_rule_admits(m, needs.wind_speed, c, table)
                        and (c["valid"] or "exceed" not in c["why"])}
            assert p.wave_model in admitted, (needs, p.candidates)
            chosen = by[p.wave_model]
            for m in admitted - {p.wave_model}:
                assert chosen["ms"] <= by[m]["ms"] and "costs more than" in by[m]["why"], (m, p.candidates)
            assert p.cost_ms["waves"] == pytest.approx(chosen["ms"])
            if p.wave_model in ("sines", "gerstner"):  # ms = c0 + c1 * points * waves (tables module)
                w = table["waves"][p.wave_model]
                assert chosen["ms"] == pytest.approx(w["c0_ms"] + w["ms_per_point_wave"] * p.grid_resolution ** 2
                                                     * p.wave_count)
            if p.wave_model == "spectral":
                assert p.fft_resolution in (64, 128, 256, 512) and 1 <= p.cascades <= 4
                assert list(p.patch_sizes) == sorted(p.patch_sizes, reverse=True)


def test_wind_bands_pick_the_simplest_model(rng):
    """Still water is flat, calm water sines, whitecaps need the spectral ocean, whatever the costs."""
    for table in tables(rng, 6):
        assert plan(SceneNeeds(extent=30.0, wind_speed=0.1), table).wave_model == "flat"
        assert plan(SceneNeeds(extent=30.0, wind_speed=2.0), table).wave_model == "sines"
        p = plan(SceneNeeds(extent=2000.0, wind_speed=14.0), table)
        assert p.wave_model == "spectral" and p.cascades >= 2  # wider than a patch: >= 2 cascades
        rejected = {c["model"]: c for c in p.candidates}
        assert not rejected["gerstner"]["valid"] and "Beaufort 6" in rejected["gerstner"]["why"]


def test_gerstner_or_spectral_goes_by_the_measured_cost(rng):
    """In the band where both apply, a fixed cost of 1e6 ms on one model in a copy of a table
    (more than any per-point cost the synthetic tables reach) flips the choice to the other."""
    table = synthetic_table(rng)
    needs = SceneNeeds(extent=300.0, camera_distance=30.0, wind_speed=6.0)
    dear_fft = copy.deepcopy(table)
    dear_fft["ocean"]["c0_ms"] = 1e6
    dear_g = copy.deepcopy(table)
    dear_g["waves"]["gerstner"]["c0_ms"] = 1e6
    assert plan(needs, dear_fft).wave_model == "gerstner"
    assert plan(needs, dear_g).wave_model == "spectral"


def capable(method: str, needs: SceneNeeds, table) -> bool:
    """What each reflection pass can show (module docstring)."""
    calm = needs.wind_speed < CALM_WIND
    if method == "cubemap":
        return not (needs.reflect_dynamic or needs.reflect_offscreen)
    if method == "planar":
        return calm and needs.extent <= 500.0
    if method == "ssr":
        return not needs.reflect_offscreen and table["render"]["refl_ssr"]["fallback_fraction"] <= SSR_MAX_FALLBACK
    if method == "hybrid":
        return not needs.reflect_offscreen
    return True


def test_reflection_is_the_cheapest_capable_pass(rng):
    for table in tables(rng):
        for _ in range(8):
            needs = random_needs(rng)
            p = plan(needs, table)
            by = {c["method"]: c for c in p.reflection_candidates}
            assert set(by) == set(REFLECTIONS)
            ok = {m for m in REFLECTIONS if capable(m, needs, table)}
            assert p.reflection in ok and "raytrace" in ok, (needs, by)
            mpix = needs.image_width * needs.height / 1e6
            for m in ok:  # the measured cost at the image size: ms = c0 + c1 Mpx
                row = table["render"][REFL_CASES[m]]
                assert by[m]["ms"] == pytest.approx(row["c0_ms"] + row["ms_per_mpix"] * mpix)
                assert by[p.reflection]["ms"] <= by[m]["ms"]
            for m in set(REFLECTIONS) - ok:
                assert not by[m]["valid"] and by[m]["why"] and "costs more" not in by[m]["why"]
            assert p.render_ms["reflection"] == pytest.approx(by[p.reflection]["ms"])


def test_reflection_choice_follows_the_costs(rng):
    """A calm pool with a swimmer: planar when it is cheapest; 10 x dearer than hybrid flips it
    to hybrid; an SSR that never fell back becomes a candidate and wins when cheapest."""
    table = synthetic_table(rng)
    r = table["render"]
    for m in REFLECTIONS:
        r[REFL_CASES[m]]["c0_ms"] = 0.0
    r["refl_planar"]["ms_per_mpix"] = 1.0
    r["refl_hybrid"]["ms_per_mpix"] = 2.0
    r["refl_raytrace"]["ms_per_mpix"] = 4.0
    r["refl_ssr"].update(ms_per_mpix=0.5, fallback_fraction=0.5)
    pool = SceneNeeds(extent=20.0, camera_distance=8.0, wind_speed=1.0, reflect_dynamic=True, image_width=640)
    p = plan(pool, table)
    assert p.reflection == "planar" and "render passes at 640 x 360" in p.explain()
    assert p.render_ms["reflection"] == pytest.approx(640 * 360 / 1e6)
    r["refl_planar"]["ms_per_mpix"] = 20.0
    assert plan(pool, table).reflection == "hybrid"
    r["refl_ssr"]["fallback_fraction"] = 0.0
    assert plan(pool, table).reflection == "ssr"
    # objects off screen: only ray tracing shows them
    assert plan(SceneNeeds(**(pool.__dict__ | {"reflect_offscreen": True})), table).reflection == "raytrace"


def test_caustics_rule(rng):
    """A visible floor gets caustics, ray traced on a GPU (its measured cost reported), the
    projected texture on a CPU; a deep floor none."""
    table = synthetic_table(rng)
    pool = dict(extent=20.0, camera_distance=8.0, wind_speed=1.0, water_depth=1.5)
    cpu, gpu = plan(SceneNeeds(**pool), table), plan(SceneNeeds(**pool, device="gpu"), table)
    assert cpu.caustics == "texture" and "caustics" not in cpu.render_ms
    assert gpu.caustics == "raytrace" and gpu.render_ms["caustics"] == table["render"]["caustics_raytrace"]["ms"]
    assert plan(SceneNeeds(extent=2000.0, wind_speed=8.0), table).caustics == "none"


def test_body_samples_are_the_fewest_that_meet_the_bound(rng):
    """Per axis: the first row of the measured body-sample errors at or under the bound; none
    under it: the finest row, and the error bound is reported as not met."""
    for _ in range(10):
        table = synthetic_table(rng)
        rows = table["stability"]["body_sample_error"]["rows"]
        bound = log_uniform(rng, rows[-1][2], 1.0)
        p = plan(SceneNeeds(extent=300.0, wind_speed=6.0, bodies=3, error=bound), table)
        want = next(r for r in rows if r[2] <= bound)
        assert p.body_samples_per_axis == want[0] and p.body_error == want[2] <= bound
        b = table["bodies"]
        assert p.cost_ms["bodies"] == pytest.approx(b["c0_ms"] + b["ms_per_sample"] * 3 * want[0] ** 3)
        tight = plan(SceneNeeds(extent=300.0, wind_speed=6.0, bodies=3, error=0.5 * rows[-1][2]), table)
        assert tight.body_samples_per_axis == rows[-1][0] and not tight.meets_error
        assert "NOT met" in tight.explain()


def test_costs_grow_with_what_the_scene_asks(rng):
    """More bodies, a tighter error, a wider calm pond or a larger image never cost less."""
    for table in tables(rng, 8):
        base = random_needs(rng, bodies=0, error=1e-2)
        last = -1.0
        for bodies in (0, 1, 4, 40):
            p = plan(SceneNeeds(**(base.__dict__ | {"bodies": bodies})), table)
            assert p.total_ms >= last
            last = p.total_ms
        samples = [plan(SceneNeeds(**(base.__dict__ | {"bodies": 5, "error": e})), table).body_samples_per_axis
                   for e in (1e-1, 1e-2, 3e-3, 1e-3, 1e-4)]
        assert samples == sorted(samples)
        pond = [plan(SceneNeeds(extent=x, camera_distance=10.0, wind_speed=2.0), table).total_ms
                for x in (5.0, 20.0, 80.0, 320.0)]
        assert pond == sorted(pond), pond
        refl = [plan(SceneNeeds(**(base.__dict__ | {"image_width": w})), table).render_ms["reflection"]
                for w in (320, 640, 1280, 1920)]
        assert refl == sorted(refl)


def test_budget_rule(rng):
    """A budget that is met changes nothing; one under the cost coarsens the grid (4 x fewer
    vertices a step, at most 3) and the plan says whether it then fits; one under any cost is
    reported as NOT met."""
    for table in tables(rng, 8):
        needs = random_needs(rng, bodies=0, wind_speed=float(rng.choice([1.0, 5.0, 14.0])), extent=2000.0,
                             camera_distance=5.0, image_width=1920)
        free = plan(needs, table)
        same = plan(SceneNeeds(**(needs.__dict__ | {"budget_ms": 2 * free.total_ms + 1e-6})), table)
        assert same.meets_budget and same.grid_resolution == free.grid_resolution
        assert same.total_ms == pytest.approx(free.total_ms)
        budget = 0.5 * free.total_ms
        cut = plan(SceneNeeds(**(needs.__dict__ | {"budget_ms": budget})), table)
        assert cut.grid_resolution < free.grid_resolution and cut.total_ms < free.total_ms
        assert cut.meets_budget == (cut.total_ms <= budget)
        assert ("budget %g ms: met" % budget in cut.explain()) == cut.meets_budget
        none = plan(SceneNeeds(**(needs.__dict__ | {"budget_ms": 1e-9})), table)
        assert not none.meets_budget and "NOT met" in none.explain()
        assert any("budget not met" in r for r in none.reasons)


def test_far_water_error_is_reported(rng):
    """The planned error adds the measured float32 error at the farthest water point; a bound
    under it is reported as not met, naming float32."""
    table = synthetic_table(rng)
    near = plan(SceneNeeds(extent=100.0, wind_speed=5.0, origin_distance=10.0), table)
    far = plan(SceneNeeds(extent=100.0, wind_speed=5.0, origin_distance=1e4), table)
    assert far.error > near.error
    rows = table["stability"]["far_precision"]["rows"]
    assert far.error >= max(rows[4][1:])  # 1e4 m is a row: the interpolation is exact there
    bad = plan(SceneNeeds(extent=100.0, wind_speed=5.0, origin_distance=1e4, error=0.5 * max(rows[4][1:])), table)
    assert not bad.meets_error and "float32" in bad.explain()


def test_bad_needs():
    for kw, msg in ((dict(extent=-1.0), "extent"), (dict(fov=0.0), "fov"), (dict(device="tpu"), "device"),
                    (dict(error=0.0), "error"), (dict(bodies=-1), "bodies"), (dict(water_depth=0.0), "water_depth")):
        with pytest.raises(WarpwaterError, match=msg):
            plan(SceneNeeds(**kw))


# --------------------------------------------------------------------------------------------
# measured: the chosen configuration's error against the float64 reference


def measured_error(p: Plan, rng) -> float:
    """Run the chosen model at a tiny size against float64: analytic models at random points
    near the water's farthest distance from the origin, relative to sum A; the spectral ocean's
    height map (N <= 64) at random texels against the direct sum over every mode, plus its
    periodic lookup at that distance."""
    model = p.build_model(seed=int(rng.integers(1000)))
    d = p.needs.extent / math.sqrt(2) if p.needs.origin_distance is None else p.needs.origin_distance
    xz = rng.uniform(-10, 10, (256, 2)) + np.array([d, 0.0])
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
    """From the shipped table (whatever its figures): the planned error meets the bound and the
    chosen model, run, does too."""
    bound = float(rng.choice([1e-2, 3e-3, 1e-3]))
    p = plan(SceneNeeds(**{**needs.__dict__, "error": bound}))
    assert p.meets_error, p.explain()
    got = measured_error(p, rng)
    print(f"{p.wave_model}: measured {got:.2e}, planned {p.error:.2e}, bound {bound:.0e}")
    assert got <= bound


# --------------------------------------------------------------------------------------------
# tables and scenes


def test_shipped_tables_have_what_the_planner_reads():
    for kind in ("cpu", "gpu"):
        t = load_table(kind)
        assert t["meta"]["path"].endswith(f"{kind}.json") and not t["meta"]["stand_in"]
        for case in ("sines", "gerstner"):
            assert t["waves"][case]["ms_per_point_wave"] > 0 and t["waves"][case]["error"] >= 0
        assert t["ocean"]["ms_per_cascade_n2logn"] > 0 and t["ocean"]["ms_per_point_cascade"] > 0
        assert t["bodies"]["ms_per_sample"] > 0
        for case in REFL_CASES.values():
            assert t["render"][case]["ms_per_mpix"] > 0 and 0 <= t["render"][case]["fallback_fraction"] <= 1
        assert t["stability"]["far_precision"]["rows"] and t["stability"]["body_sample_error"]["rows"]
    assert load_table("gpu")["meta"]["device"].startswith("cuda")


def test_table_fit_and_errors(tmp_path, rng):
    """A table fitted from bench rows has the planner's keys and recovers the rows' cost law."""
    c0, c1 = log_uniform(rng, 1e-3, 1.0), log_uniform(rng, 1e-7, 1e-4)
    rows = [{"area": "waves", "case": "sines", "quality": q, "size": 1000, "ms": c0 + c1 * 1000 * q,
             "error": 1e-6} for q in (4, 16)]
    fitted = build_table(rows)
    assert fitted["waves"]["sines"]["ms_per_point_wave"] == pytest.approx(c1, rel=1e-6)
    assert fitted["waves"]["sines"]["c0_ms"] == pytest.approx(c0, rel=1e-6)
    with pytest.raises(WarpwaterError, match="cannot be read"):
        load_table(str(tmp_path / "missing.json"))


def test_table_from_rows_of_another_device(tmp_path, monkeypatch, quick_stability):
    """``--rows`` from a GPU machine, fitted on this one: the rows' device in the meta, the
    stability sections measured here (``--measure-on cpu``, recorded), the lookup estimated; the
    render section fits ms = c0 + c1 Mpx per pass with the ray-traced frame as ``refl_raytrace``.
    The stability sections are the quick report's (tests/bench/conftest.py), measured on the CPU
    once for all bench tests: this test checks where they are measured and that they land in the
    table, test_stability.py what they measure."""
    from warpwater.bench import stability
    from warpwater.bench.tables import main as tables_main

    asked = []

    def measured_quick(device=None, quick=False, echo=False):
        asked.append(str(device))
        return quick_stability["sections"]

    monkeypatch.setattr(stability, "run_stability", measured_quick)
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
    assert asked == ["cpu"]
    t = json.loads(out.read_text())
    assert t["meta"]["device"] == "cuda:0" and t["meta"]["stability_device"] == "cpu"
    assert t["ocean"].get("lookup_estimated")
    assert set(t["stability"]) == {s["key"] for s in quick_stability["sections"]}
    assert t["render"]["refl_planar"]["c0_ms"] == pytest.approx(0.1, rel=1e-6)
    assert t["render"]["refl_planar"]["ms_per_mpix"] == pytest.approx(0.2, rel=1e-6)
    assert t["render"]["refl_raytrace"]["ms_per_mpix"] == pytest.approx(2.0, rel=1e-6)
    t["meta"]["path"] = str(out)
    assert plan(SceneNeeds(wind_speed=1.0, extent=20.0, reflect_dynamic=True), t).reflection == "planar"


def test_plan_scene_and_cli(capsys, tmp_path, rng):
    """Scene needs read from USD (wind from the wave model, bodies that must reflect, extent),
    the pond's calm water is sines, and the CLI prints the plan from ``--table``."""
    pytest.importorskip("pxr")
    table = synthetic_table(rng)
    pond = plan_scene(os.path.join(ASSETS, "pond_sines.usda"), table=table)
    hull = plan_scene(os.path.join(ASSETS, "hull_sea.usda"), table=table)
    assert pond.wave_model == "sines" and pond.needs.wind_speed < CALM_WIND and pond.needs.bodies == 0
    assert hull.wave_model in ("gerstner", "spectral") and hull.needs.wind_speed >= CALM_WIND
    assert hull.needs.bodies >= 1 and hull.needs.reflect_dynamic and hull.reflection not in ("cubemap",)
    for p in (pond, hull):
        assert p.needs.extent > 0 and p.needs.camera_distance > 0
    path = tmp_path / "table.json"
    path.write_text(json.dumps(table))
    parser = argparse.ArgumentParser()
    add_plan_parser(parser.add_subparsers(dest="command"))
    budget = 10 * plan_scene(os.path.join(ASSETS, "hull_sea.usda"), table=str(path), error=1e-3).total_ms
    args = parser.parse_args(["plan", os.path.join(ASSETS, "hull_sea.usda"), "--budget-ms", f"{budget:g}",
                              "--error", "1e-3", "--table", str(path)])
    assert cmd_plan(args) == 0
    out = capsys.readouterr().out
    assert hull.wave_model in out and f"budget {budget:g} ms: met" in out and "table.json" in out


@pytest.mark.parametrize("name", sorted(f for f in os.listdir(ASSETS) if f.endswith(".usda")))
def test_every_asset_plans_with_the_shipped_table(name):
    pytest.importorskip("pxr")
    p = plan_scene(os.path.join(ASSETS, name))
    assert p.wave_model in ("flat", "sines", "gerstner", "spectral") and p.total_ms >= 0
    assert p.reflection in REFLECTIONS and p.explain()
