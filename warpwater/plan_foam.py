"""The planner's spray budget and foam-field cost (issue 21).

From the measured table's ``foam`` section (:mod:`warpwater.bench.tables`, fitted from
``warpwater bench foam``): a spray step of P particles costs ms = c0 + c1 P and a foam step on an
N^2 grid ms = c0 + c1 N^2. The spray budget (``warpwater:spray_budget``, the ring's slot count) is
the largest of :data:`SPRAY_BUDGETS` whose step fits what is left of the frame budget after the
simulation and the foam step (without a frame budget: :data:`DEFAULT_SPRAY_BUDGET`, the largest
that costs at most :data:`SPRAY_SHARE` of a 60 Hz frame). None fits: the smallest, said so. A
table without a foam section: the default budget, its cost unmeasured.
"""

import math

SPRAY_BUDGETS = (1_000, 10_000, 100_000, 1_000_000)
DEFAULT_SPRAY_BUDGET = 100_000
"""``SpraySettings.budget``'s default."""
SPRAY_SHARE = 0.1
"""Without a frame budget, spray may take this share of a 60 Hz frame (1.67 ms)."""
FOAM_RESOLUTION = 256
"""The foam grid the scene driver builds by default (``warpwater:foamfield_resolution``)."""


def choose_foam(table, ms_left: float | None, foam_resolution: int = FOAM_RESOLUTION) -> dict:
    """{"spray_budget", "spray_ms", "foam_ms", "reason"} (module docstring); ms NaN where unmeasured."""
    sec = (table or {}).get("foam") or {}
    fs, ss = sec.get("foam_step"), sec.get("spray_step")
    foam_ms = fs["c0_ms"] + fs["ms_per_cell"] * foam_resolution**2 if fs else math.nan
    if not ss:
        return {"spray_budget": DEFAULT_SPRAY_BUDGET, "spray_ms": math.nan, "foam_ms": foam_ms,
                "reason": f"spray: {DEFAULT_SPRAY_BUDGET} particles (the default; the table has no measured spray step)"}

    def cost(p):
        return ss["c0_ms"] + ss["ms_per_particle"] * p

    limit = (SPRAY_SHARE * 1000.0 / 60.0) if ms_left is None else ms_left - (0.0 if math.isnan(foam_ms) else foam_ms)
    fits = [p for p in SPRAY_BUDGETS if cost(p) <= limit]
    if ms_left is None and not fits:
        fits = [DEFAULT_SPRAY_BUDGET] if cost(DEFAULT_SPRAY_BUDGET) <= limit else []
    if fits:
        p = max(fits)
        why = (f"spray: {p} particles, {cost(p):.2f} ms a step, the most that fit "
               + (f"the {ms_left:.2f} ms the simulation leaves" if ms_left is not None
                  else f"{SPRAY_SHARE:.0%} of a 60 Hz frame"))
    else:
        p = SPRAY_BUDGETS[0]
        why = f"spray: {p} particles ({cost(p):.2f} ms a step), the fewest; none fits {limit:.2f} ms"
    return {"spray_budget": p, "spray_ms": cost(p), "foam_ms": foam_ms, "reason": why}
