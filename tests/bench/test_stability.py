"""The stability report generator: `--quick` writes a complete doc (every section, tables,
charts) atomically, and the measured quantities meet the bounds the report states."""

import os

import numpy as np
import pytest

from warpwater.bench import stability


@pytest.fixture(scope="module")
def report(quick_stability):
    """(doc path, sections by key) of the quick report, measured once (tests/bench/conftest.py)."""
    return quick_stability["out"], {s["key"]: s for s in quick_stability["sections"]}


def test_quick_doc_is_complete(report):
    out, sections = report
    text = out.read_text()
    for s in sections.values():
        assert f"## {s['title']}" in text
        assert s["finding"] in text
    for key in ("gerstner_folding", "sines_spikiness", "buoyancy_blowup", "body_sample_error", "fft_tiling",
                "far_precision", "dynamic_dispersion", "dynamic_dt", "dynamic_coupling", "dynamic_border"):
        assert sections[key]["rows"], key
    for key, issue in (("flow_stretch", 7), ("ssr_misses", 6)):
        assert sections[key]["rows"] or f"pending issue {issue}" in sections[key]["finding"]
    assert not [f for f in os.listdir(out.parent) if f.startswith(".") or f.endswith(".tmp")]  # atomic write
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    for key in ("gerstner_folding", "sines_spikiness", "fft_tiling", "far_precision", "dynamic_dispersion",
                "dynamic_dt", "dynamic_coupling", "dynamic_border"):
        assert (out.parent / f"stability_{key}.png").stat().st_size > 1000
        assert f"(stability_{key}.png)" in text


def test_gerstner_folding_bound(report):
    """J >= 1 - S at every measured point (float32 tolerance 1e-4), J > 0 for S < 1, and it
    folds somewhere below S = 1.6."""
    s = report[1]["gerstner_folding"]
    for waves, total, j, bound in s["rows"]:
        assert j >= bound - 1e-4
        if total < 1.0:
            assert j > 0.0
    assert s["onset"] and all(1.0 <= v <= 1.6 for v in s["onset"].values())


def test_spikiness_bound(report):
    """max slope <= sum k A (|grad h| <= sum_i k_i A_i |f'| with |f'| <= 1 for plain sines);
    equal amplitudes are spikier than fBm gains at 16 octaves."""
    rows = report[1]["sines_spikiness"]["rows"]
    for name, octaves, smax, srms, crest, bound in rows:
        assert srms <= smax
        if "sharp" not in name:
            assert smax <= bound * (1 + 1e-4)
    by = {(r[0], r[1]): r[2] for r in rows}
    assert by[("no gains 1.0/1.18", 16)] > 2 * by[("fBm gains 0.82/1.18", 16)]


def test_buoyancy_blowup_matches_theory(report):
    """Semi-implicit Euler on a linear heave spring blows up at omega h = 2; bisection of 6
    halvings of [0.5, 4] / omega resolves it to 0.06."""
    for _, h, wh, _ in report[1]["buoyancy_blowup"]["rows"]:
        assert abs(wh - 2.0) < 0.07


def test_tiling_and_precision(report):
    tiling = {r[0]: r[2] for r in report[1]["fft_tiling"]["rows"]}
    assert tiling[1] > 0.999 and max(tiling[c] for c in (2, 3, 4)) < 0.5
    far = report[1]["far_precision"]["rows"]
    near = far[0]
    assert near[0] == 0.0 and max(near[1:]) < 1e-5  # float32 at the origin
    errs = np.array([r[1] for r in far])
    assert errs[-1] > 10 * errs[0]  # the error grows with the distance (10 km vs 0)
    body = report[1]["body_sample_error"]["rows"]
    assert body[-1][2] < body[0][2]  # more samples, less error


def test_flow_stretch_matches_theory(report):
    """The channel's bank shear 4 U / w (1 - h / w) is exact for the bilinear map of a quadratic
    profile at cell centres: measured stretch = T/2 of it to float32 (1e-5 relative)."""
    s = report[1]["flow_stretch"]
    if not s["rows"]:
        pytest.skip(s["finding"])
    for t, got, want in s["rows"]:
        assert got == pytest.approx(want, rel=1e-5)


def test_ssr_misses_grow_at_the_edge_and_behind_occluders(report):
    """SSR reflects only what is on screen and in the depth buffer: the miss fraction is larger
    with the box at the top edge than well inside, and larger with an occluder in front."""
    s = report[1]["ssr_misses"]
    if not s["rows"]:
        pytest.skip(s["finding"])
    clear = [r for r in s["rows"] if r[1] == "no"]
    occluded = [r for r in s["rows"] if r[1] == "yes"]
    assert all(0.0 <= r[4] <= 1.0 and r[3] > 20 for r in s["rows"])
    assert clear[-1][4] > clear[0][4] + 0.2  # box at the top edge vs 9 px inside (quick: targets 0, -3)
    assert np.mean([r[4] for r in occluded]) > np.mean([r[4] for r in clear if r[2] > 0]) - 1e-9


def test_ssr_budget_only_cuts_long_marches(report):
    """Per frame, hits grow and budget-spent rays shrink with the budget; the default (96 cells)
    finds what no budget finds; 4 cells lose most hits and raise the error."""
    rows = report[1]["ssr_budget"]["rows"]
    for frame in {r[0] for r in rows}:
        g = [r for r in rows if r[0] == frame]
        assert [r[1] for r in g][-1] == "none" and g[-1][3] == 0
        assert all(a[2] <= b[2] and a[3] >= b[3] for a, b in zip(g, g[1:]))
        default = next(r for r in g if r[1] == 96)
        assert default[2] == g[-1][2] and default[4] == pytest.approx(g[-1][4], rel=1e-6)
        assert g[0][2] < 0.5 * g[-1][2] and g[0][4] > 10 * g[-1][4]


def test_dynamic_dispersion_is_exact_and_sampling_sets_the_resolution(report):
    """The layer's per-mode step is exact: a mode's phase may only drift by the float32 rounding of
    its cos / sin coefficients (relative 6e-8 each, so <= 1.2e-7 rad a step, a speed error <=
    1.2e-7 / (w dt); twice that here). The sampled surface is bilinear between samples: its max
    error is at most 1 - cos(pi dx / lambda) plus the float32 state's decay (<= 2.5e-7 of A a step,
    docs/dynamic_waves.md: 2.7e-7 of the energy a step), and 1 % / 2 % need 22.2 / 15.7 cells per
    wavelength."""
    s = report[1]["dynamic_dispersion"]
    dt = 0.1
    for depth, ppw, kd, speed, surf, bound in s["rows"]:
        k = 2.0 * np.pi / ppw  # dx = 1 m
        kk = k if depth == "deep" else k * np.tanh(kd)
        assert abs(speed) <= 2.4e-7 / (np.sqrt(9.81 * kk) * dt)
        assert surf <= bound + s["steps"] * 2.5e-7
        assert surf >= 0.5 * bound  # the chord error is there (a crest within a quarter cell of the middle)
    assert s["cells_for"]["1%"] == pytest.approx(22.2, abs=0.05)
    assert s["cells_for"]["2%"] == pytest.approx(15.7, abs=0.05)
    assert all(r[4] < 0.01 for r in s["rows"] if r[1] >= 22.2)


def test_dynamic_free_layer_never_gains_energy(report):
    """No band, no damping, dt up to the allowed 1 s (omega_max dt ~ 6.6): the energy never rises
    between checks and loses at most 6e-7 a step (the FFT round trip and the rounded-down decay
    factors, ~2.7e-7 a step measured in tests/waves/test_dynamic.py; twice that)."""
    s = report[1]["dynamic_dt"]
    assert s["worst_growth"] <= 0.0
    assert max(r[1] for r in s["rows"]) == 1.0 and max(r[4] for r in s["rows"]) > 2.0
    for depth, dt, steps, t, wdt, drift, rise in s["rows"]:
        assert -6e-7 * steps <= drift <= 0.0


def test_dynamic_coupling_onset_is_above_the_refusal(report):
    """The coupled heave decays at omega_0 dt = 0.3 (accepted by CoupledStep) and grows by 0.6; the
    onset lies above what CoupledStep accepts (MAX_OMEGA_DT omega_0 / omega_max = 0.316 for this
    box), so no accepted step is unstable."""
    s = report[1]["dynamic_coupling"]
    by = {r[3]: r for r in s["rows"] if "one-way" not in r[0]}
    assert by[0.3][7] == "decays" and by[0.3][8] == "accepted" and by[0.6][7] == "grows"
    import warpwater.bodies as wb
    from warpwater.bodies.wave_sources import MAX_OMEGA_DT

    b = wb.BodyBuilder()
    b.add_box((0.5, 0.25, 0.5), density=500.0, samples_per_axis=4)
    bound = float(b.finalize("cpu").heave_frequency_bound(1000.0, 9.81)[0])
    assert s["refused_above"] == pytest.approx(MAX_OMEGA_DT * np.sqrt(1000.0 * 9.81 / 250.0) / bound, rel=1e-3)
    assert s["refused_above"] < s["lowest_onset"] <= 0.6
    assert all(r[7] != "grows" for r in s["rows"] if r[8] == "accepted")
    control = [r for r in s["rows"] if "one-way" in r[0]]
    assert control and all(r[7] == "neutral" for r in control)  # no exchange, no growth: the limit is the coupling's


def test_dynamic_border_reflection_falls_with_width(report):
    """A packet of lambda = 8 m (dx = 1 m): a 4-cell band (W / lambda = 0.5) reflects > 1e-3 of its
    energy, 16 cells (W = 2 lambda) < 1e-4; reflection falls with every wider band."""
    rows = report[1]["dynamic_border"]["rows"]
    g = [r for r in rows if r[0] == 8.0]
    assert [r[1] for r in g] == sorted(r[1] for r in g)
    assert all(a[4] > b[4] for a, b in zip(g, g[1:]))
    by = {r[1]: r[4] for r in g}
    assert by[4] > 1e-3 and by[16] < 1e-4
    assert all(r[6] < 1e-12 for r in rows)  # the packet starts travelling +x only
