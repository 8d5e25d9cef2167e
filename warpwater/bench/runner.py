"""The benchmark harness: areas register a ``run(device, repeats, quick) -> list[dict]``.

Every row has ``area, case, quality, size, device, ms`` (median, device-synchronised),
``baseline, baseline_ms, speedup`` (a baseline measured in the same run; speedup =
baseline_ms / ms) and ``error, error_metric`` (against that area's reference).
"""

import importlib
import json

from ..core import WarpwaterError, atomic_output, check_int, resolve_device

AREAS = {
    "waves": "warpwater.bench.waves_bench",
    "fft": "warpwater.bench.fft_bench",
    "ocean": "warpwater.bench.ocean_bench",
    "bodies": "warpwater.bench.bodies_bench",
    "flow": "warpwater.bench.flow_bench",
    "render": "warpwater.bench.render_bench",
    "volume": "warpwater.bench.volume_bench",
    "threads": "warpwater.bench.threads_bench",
    "dynamic": "warpwater.bench.dynamic_bench",
    "worlds": "warpwater.bench.worlds_bench",
    "foam": "warpwater.bench.foam_bench",
    "view": "warpwater.bench.view_bench",
}
"""Area name -> module with ``run(device=None, repeats=10, quick=False)``."""

PEERS = {"blender": "warpwater.bench.peer_blender"}
"""``--peer`` name -> module with ``run(device, repeats, quick, python=None)``: another tool timed
beside warpwater in the same run, when it is installed (skipped with a note otherwise)."""


def run_bench(area=None, device=None, json_path=None, repeats=10, quick=False, echo=True, peer=None,
              peer_python=None) -> list[dict]:
    """Run one area (or ``"all"``), then the ``peer`` comparison if one is named, print a table per
    area, optionally write JSON; return the rows. ``area`` None: ``"all"`` without a peer, no area
    with one. ``peer_python``: the interpreter that runs the peer (see the peer's module)."""
    repeats = check_int("repeats", repeats, 1, 10000)
    if peer is not None and peer not in PEERS:
        raise WarpwaterError(f"--peer must be one of {', '.join(PEERS)}; got {peer!r}")
    if area is None:
        names = [] if peer is not None else list(AREAS)
    else:
        names = list(AREAS) if area == "all" else [area]
    for name in names:
        if name not in AREAS:
            raise WarpwaterError(f"bench area must be one of {', '.join(['all', *AREAS])}; got {area!r}")
    if json_path is not None:
        with atomic_output(json_path, "--json"):
            pass  # fail early on an unwritable path, before minutes of benchmarking
    rows = []
    for name in names:
        mod = importlib.import_module(AREAS[name])
        area_rows = mod.run(device=device, repeats=repeats, quick=quick)
        rows.extend(area_rows)
        if echo:
            print(format_table(area_rows))
            goals = getattr(mod, "format_goals", None)
            if goals is not None and goals(area_rows):
                print(goals(area_rows))
    if peer is not None:
        mod = importlib.import_module(PEERS[peer])
        peer_rows = mod.run(device=device, repeats=repeats, quick=quick, python=peer_python, echo=echo)
        rows.extend(peer_rows)
        if echo and peer_rows:
            print(mod.format_rows(peer_rows))
    if json_path is not None:
        with atomic_output(json_path, "--json") as tmp:
            with open(tmp, "w") as f:
                json.dump(rows + [{"meta": run_metadata(device)}], f, indent=1)
    return rows


def run_metadata(device=None) -> dict:
    """Device, date and versions recorded beside the rows."""
    import datetime
    import platform

    import warp as wp

    d = resolve_device(device)
    return {"device": str(d), "device_name": d.name if d.is_cuda else platform.processor() or platform.machine(),
            "date": datetime.date.today().isoformat(), "warp": wp.__version__,
            "cpu_count": __import__("os").cpu_count()}


def format_table(rows) -> str:
    head = f"{'area':8} {'case':20} {'quality':>7} {'size':>9} {'device':8} {'ms':>10} {'baseline ms':>12} " \
           f"{'speedup':>8} {'error':>10}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['area']:8} {r['case']:20} {r['quality']:>7} {r['size']:>9} {r['device']:8} "
                     f"{r['ms']:10.3f} {r['baseline_ms']:12.3f} {r['speedup']:8.1f} {r['error']:10.2e}")
    if rows:
        lines.append(f"baseline: {rows[0]['baseline']}; error: {rows[0]['error_metric']}")
    return "\n".join(lines)
