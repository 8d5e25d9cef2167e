"""The planner's spray budget (warpwater.plan_foam) from a table's foam section, and the foam
table section fitted from bench rows."""

import math
import os

import pytest

from warpwater.bench.foam_bench import table_section
from warpwater.plan_from_scene import plan_scene
from warpwater.plan_foam import DEFAULT_SPRAY_BUDGET, SPRAY_BUDGETS, choose_foam

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TABLE = {"foam": {"foam_step": {"c0_ms": 0.5, "ms_per_cell": 1e-5},
                  "spray_step": {"c0_ms": 0.1, "ms_per_particle": 1e-5}}}


def test_largest_budget_that_fits():
    foam_ms = 0.5 + 1e-5 * 256**2  # 1.16 ms
    fo = choose_foam(TABLE, 3.0)  # 3 - 1.16 = 1.84 ms left: 1e5 particles cost 1.1 ms, 1e6 10.1 ms
    assert fo["spray_budget"] == 100_000 and fo["foam_ms"] == pytest.approx(foam_ms)
    assert fo["spray_ms"] == pytest.approx(0.1 + 1.0)
    assert choose_foam(TABLE, 0.5)["spray_budget"] == SPRAY_BUDGETS[0]  # none fits: the fewest, said so
    assert "none fits" in choose_foam(TABLE, 0.5)["reason"]
    assert choose_foam(TABLE, None)["spray_budget"] == 100_000  # 1.1 ms <= 10 % of 16.7 ms


def test_unmeasured_table_gives_the_default():
    fo = choose_foam({}, 10.0)
    assert fo["spray_budget"] == DEFAULT_SPRAY_BUDGET and math.isnan(fo["spray_ms"]) and math.isnan(fo["foam_ms"])


def test_table_section_fits_rows():
    rows = [{"area": "foam", "case": "foam_step", "quality": n, "ms": 1.0 + 2e-5 * n * n, "error": 1e-6}
            for n in (256, 512)]
    rows += [{"area": "foam", "case": "spray_step", "quality": p, "ms": 0.2 + 3e-6 * p, "error": 2e-6}
             for p in (10_000, 100_000, 1_000_000)]
    sec = table_section(rows)
    assert sec["foam_step"]["c0_ms"] == pytest.approx(1.0) and sec["foam_step"]["ms_per_cell"] == pytest.approx(2e-5)
    assert sec["spray_step"]["c0_ms"] == pytest.approx(0.2) and sec["spray_step"]["ms_per_particle"] == pytest.approx(3e-6)
    assert table_section([]) == {}


def test_plan_scene_sets_the_spray_budget():
    p = plan_scene(os.path.join(ROOT, "usd_assets", "shore_beach.usda"), budget_ms=1e4)
    assert p.needs.foam and p.spray_budget == SPRAY_BUDGETS[-1]  # the shipped CPU table: 1e6 fits 10 s
    assert {"foam", "spray"} <= set(p.cost_ms) and any(r.startswith("spray:") for r in p.reasons)
    assert plan_scene(os.path.join(ROOT, "usd_assets", "lake_gerstner.usda")).spray_budget is None
