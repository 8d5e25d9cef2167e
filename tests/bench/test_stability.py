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
                "far_precision"):
        assert sections[key]["rows"], key
    for key, issue in (("flow_stretch", 7), ("ssr_misses", 6)):
        assert sections[key]["rows"] or f"pending issue {issue}" in sections[key]["finding"]
    assert not [f for f in os.listdir(out.parent) if f.startswith(".") or f.endswith(".tmp")]  # atomic write
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    for key in ("gerstner_folding", "sines_spikiness", "fft_tiling", "far_precision"):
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
