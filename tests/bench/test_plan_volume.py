"""The planner's light-in-the-water rule (warpwater/plan_volume.py docstring) on synthetic tables
with random figures, on a table without a volume section, and on the committed CPU table; the
scene's scattering and camera side read from a :class:`warpwater.scene.Scene`. Planner logic
only: no kernels, no float64 references (the errors compared are the table's own figures)."""

import json
import math

import numpy as np
import pytest

from warpwater.bench.tables import load_table
from warpwater.plan import VOLUME_MAX_ERROR, SceneNeeds, plan
from warpwater.plan_from_scene import scene_needs

from .test_plan import log_uniform, synthetic_table

CALM = dict(extent=30.0, camera_distance=12.0, wind_speed=2.0, image_width=1280)
MPIX = 1280 * 720 / 1e6


def volume_entry(mode, steps, added_per_mpix, error_above, error_under):
    return {"mode": mode, "steps": steps, "c0_ms": 0.0, "ms_per_mpix": 2.0 * added_per_mpix, "added_c0_ms": 0.0,
            "added_ms_per_mpix": added_per_mpix, "error_above": error_above, "error_under": error_under,
            "error": max(error_above, error_under), "max_mpix": 0.06, "rows": 2}


def bench_like(rng):
    """The CPU bench's pattern with random figures: the fog cheapest, accurate above water and
    not under it (9-11 % there, like 4-step marches); 16 and 64 steps within 5 % under water."""
    fog = log_uniform(rng, 1.0, 10.0)
    vol = {"fog": volume_entry("fog", 1, fog, log_uniform(rng, 1e-4, 1e-2), rng.uniform(0.08, 0.2))}
    per_step = {steps: fog * steps * rng.uniform(1.5, 3.0) for steps in (4, 16, 64)}  # traced costs more at each
    for mode, scale in (("shafts", 1.0), ("traced", rng.uniform(1.05, 2.0))):
        for steps, err in ((4, rng.uniform(0.08, 0.2)), (16, rng.uniform(0.01, 0.04)), (64, rng.uniform(1e-3, 5e-3))):
            vol[f"{mode}_{steps}"] = volume_entry(mode, steps, per_step[steps] * scale,
                                                  log_uniform(rng, 1e-5, 1e-3), err)
    return vol


def table_with(rng, volume):
    t = synthetic_table(rng)
    if volume is not None:
        t["volume"] = volume
    return t


def test_no_scattering_is_deep(rng):
    t = table_with(rng, bench_like(rng))
    for under in (False, True):
        p = plan(SceneNeeds(**CALM, camera_under_water=under), t)
        assert (p.volume, p.volume_error, p.volume_candidates) == ("deep", 0.0, [])
        assert "volume" not in p.render_ms
        assert any("no scattering coefficient" in r for r in p.reasons)


def test_volume_is_the_cheapest_within_the_error_bound(rng):
    """Random tables, both camera sides: the choice is the cheapest added cost among modes whose
    error for that side is <= 5 % (else the most accurate), its cost at the image size lands in
    render_ms["volume"], and the simulation cost (total_ms) is the same as without scattering."""
    for _ in range(20):
        vol = {}
        for key in ("fog", "shafts_4", "shafts_16", "traced_4", "traced_16", "traced_64"):
            mode, steps = (key.split("_") + ["1"])[:2]
            vol[key] = volume_entry(mode, int(steps), log_uniform(rng, 0.1, 1e4), log_uniform(rng, 1e-4, 0.2),
                                    log_uniform(rng, 1e-4, 0.2))
        t = table_with(rng, vol)
        dry = plan(SceneNeeds(**CALM), t)
        for under in (False, True):
            p = plan(SceneNeeds(**CALM, water_scattering=True, camera_under_water=under), t)
            side = "error_under" if under else "error_above"
            ok = [v for v in vol.values() if v[side] <= VOLUME_MAX_ERROR]
            want = min(ok, key=lambda v: v["added_ms_per_mpix"]) if ok else min(vol.values(), key=lambda v: v[side])
            assert (p.volume, p.volume_steps, p.volume_error) == (want["mode"], want["steps"], want[side])
            assert p.render_ms["volume"] == pytest.approx(want["added_ms_per_mpix"] * MPIX, rel=1e-12)
            assert p.total_ms == dry.total_ms
            assert len(p.volume_candidates) == len(vol) and sum(c["valid"] for c in p.volume_candidates) == 1


def test_fog_above_water_a_march_under_it(rng):
    vol = bench_like(rng)
    t = table_with(rng, vol)
    above = plan(SceneNeeds(**CALM, water_scattering=True), t)
    assert (above.volume, above.volume_steps) == ("fog", 1)
    under = plan(SceneNeeds(**CALM, water_scattering=True, camera_under_water=True), t)
    assert (under.volume, under.volume_steps) == ("shafts", 16)  # the cheaper 16-step march (traced costs more)
    vol["traced_16"]["added_ms_per_mpix"] = 0.5 * vol["shafts_16"]["added_ms_per_mpix"]
    under = plan(SceneNeeds(**CALM, water_scattering=True, camera_under_water=True), table_with(rng, vol))
    assert (under.volume, under.volume_steps) == ("traced", 16)
    text = under.explain()
    assert "volume: traced, 16 steps" in text and "volume candidates: " in text
    assert "(rejected: error" in text and "under water > 5%" in text
    d = json.loads(json.dumps(under.to_dict(), default=float))
    assert d["volume"] == "traced" and d["volume_steps"] == 16 and len(d["volume_candidates"]) == len(vol)


def test_a_tight_budget_takes_what_fits(rng):
    """Under water: with the budget the simulation leaves above shafts_16's cost the bound is met;
    between the fog's and shafts_16's the most accurate that fits (here the fog, error > 5 %, said
    so); below the fog's nothing volumetric fits and the body colour ("deep") is free."""
    vol = bench_like(rng)
    t = table_with(rng, vol)
    needs = dict(CALM, water_scattering=True, camera_under_water=True)
    sim = plan(SceneNeeds(**needs), t).total_ms
    fog, s16 = (vol[k]["added_ms_per_mpix"] * MPIX for k in ("fog", "shafts_16"))
    wide = plan(SceneNeeds(**needs, budget_ms=sim + 1.01 * s16), t)
    assert (wide.volume, wide.volume_steps) == ("shafts", 16) and wide.meets_budget
    mid = plan(SceneNeeds(**needs, budget_ms=sim + 0.5 * (fog + min(vol["shafts_4"]["added_ms_per_mpix"],
                                                                      vol["traced_4"]["added_ms_per_mpix"]) * MPIX)), t)
    assert mid.volume == "fog" and mid.volume_error > VOLUME_MAX_ERROR and mid.meets_budget
    assert any("most accurate mode that fits" in r for r in mid.reasons)
    assert all("does not fit" in c["why"] or c["mode"] == "fog" for c in mid.volume_candidates
               if c["error"] <= VOLUME_MAX_ERROR)
    tight = plan(SceneNeeds(**needs, budget_ms=sim + 0.5 * fog), t)
    assert tight.volume == "deep" and "volume" not in tight.render_ms and tight.meets_budget
    assert math.isnan(tight.volume_error) and any("no volumetric mode fits" in r for r in tight.reasons)
    assert tight.total_ms == wide.total_ms == sim  # the budget bounds the volume by what the simulation leaves


def test_no_volume_section_is_the_renderers_default_unmeasured(rng):
    t = table_with(rng, None)
    for budget in (None, 1e-3):
        p = plan(SceneNeeds(**CALM, water_scattering=True, camera_under_water=True, budget_ms=budget), t)
        assert (p.volume, p.volume_steps) == ("traced", 16) and math.isnan(p.volume_error)
        assert "volume" not in p.render_ms
        assert any("no volume section" in r and "unmeasured" in r for r in p.reasons)
        assert "traced 16 (cost not measured)" in p.explain()


def test_committed_tables_volume():
    """cpu.json carries a volume section (fitted from `warpwater bench volume`), which the
    planner uses; a table without one (gpu.json until a GPU run adds it) gives the default."""
    cpu = load_table("cpu")
    vol = cpu["volume"]
    assert {"fog", "shafts_16", "traced_16"} <= set(vol)
    for v in vol.values():
        assert v["added_ms_per_mpix"] >= 0 and v["ms_per_mpix"] > 0
        assert 0 <= v["error_above"] <= v["error"] and 0 <= v["error_under"] <= v["error"]
    for under in (False, True):
        p = plan(SceneNeeds(**CALM, water_scattering=True, camera_under_water=under), cpu)
        side = "error_under" if under else "error_above"
        ok = [v for v in vol.values() if v[side] <= VOLUME_MAX_ERROR]
        assert ok and p.volume_error <= VOLUME_MAX_ERROR and p.render_ms["volume"] > 0
        assert p.render_ms["volume"] == pytest.approx(min(v["added_ms_per_mpix"] for v in ok) * MPIX, rel=1e-12)
    gpu = load_table("gpu")
    p = plan(SceneNeeds(**CALM, water_scattering=True, device="gpu"), gpu)
    assert p.volume in ("fog", "shafts", "traced") and (("volume" in gpu) == ("volume" in p.render_ms))


def test_scene_needs_reads_scattering_and_the_camera_side():
    """Scattering from the bodies' optics (a preset with sigma_s > 0; none, pure water, or an
    explicit zero do not scatter); the camera under water below a body's rest level at its
    (x, z): the prim's transform and a still-water layer's level raise it."""
    from warpwater.io import CameraSpec
    from warpwater.io.water_optics import WaterOptics
    from warpwater.scene import Scene, WaterBody
    from warpwater.waves import FlatWater

    def needs(optics, cam_y, level=0.0, raise_y=0.0, cam_x=0.0):
        m = np.eye(4)
        m[3, 1] = raise_y
        body = WaterBody(FlatWater(level=level), size=(40.0, 40.0), optics=optics, local_to_world=m)
        return scene_needs(Scene([body], camera=CameraSpec(position=(cam_x, cam_y, 0.0), target=(1.0, cam_y, 5.0))))

    murky = WaterOptics(preset="jerlov_iii")
    assert needs(murky, 2.0).water_scattering and not needs(murky, 2.0).camera_under_water
    assert not needs(None, 2.0).water_scattering and not needs(WaterOptics(preset="pure_water"), 2.0).water_scattering
    assert not needs(WaterOptics(scattering=(0.0, 0.0, 0.0)), 2.0).water_scattering
    assert needs(murky, -1.0).camera_under_water and not needs(murky, -1.0, cam_x=30.0).camera_under_water
    assert needs(murky, 1.0, level=1.5).camera_under_water and needs(murky, 1.0, raise_y=1.5).camera_under_water
    assert not needs(murky, 1.0, level=0.5).camera_under_water
    assert plan(needs(murky, -1.0), load_table("cpu")).volume != "deep"


def test_reduced_resolution_rows_are_candidates(rng):
    """A table row marched at 1/4 resolution (``resolution`` 4) that is cheaper and within 5 %
    wins, and the plan names the renderer's volume_resolution."""
    vol = bench_like(rng)
    cheap = dict(vol["traced_16"], resolution=4, added_c0_ms=0.0,
                 added_ms_per_mpix=0.5 * vol["fog"]["added_ms_per_mpix"])
    vol["traced_r4_16"] = cheap
    p = plan(SceneNeeds(**CALM, water_scattering=True, camera_under_water=True), table_with(rng, vol))
    assert (p.volume, p.volume_steps, p.volume_resolution) == ("traced", 16, 4)
    assert "volume_resolution 4" in p.explain() and "at 1/4 resolution" in " ".join(p.reasons)
