"""Measured cost and error tables for the planner (:mod:`warpwater.plan`).

A table is a JSON dict fitted from `warpwater bench --json` rows (areas waves, ocean, bodies) and
the stability report's sections (:mod:`warpwater.bench.stability`). The package ships
``cpu.json``, measured on the development CPU. To measure one for another machine (a GPU)::

    python -m warpwater.bench.tables --device cuda:0 --out warpwater/bench/tables/gpu.json
    # or, from existing bench results:
    warpwater bench all --device cuda:0 --json gpu_rows.json
    python -m warpwater.bench.tables --rows gpu_rows.json --device cuda:0 --out gpu.json

Fitted models (least squares on the rows, all times in ms):

- analytic waves: ms = c0 + c1 * points * waves  (per case: sines, sines_sharp_warp, gerstner);
- FFT ocean step: ms = c0 + c1 * cascades * N^2 log2 N;
- ocean lookup: ms = c1 * points * cascades (measured here: ``SpectralOcean.evaluate``);
- bodies: ms = c0 + c1 * bodies * samples (one solver step, sines and Gerstner rows);
- render passes (area render): ms = c0 + c1 * megapixels per reflection / refraction technique
  (``refl_cubemap``, ``refl_planar``, ``refl_ssr``, ``refl_hybrid``, ``refr_screen``; the
  ray-traced frame they are compared with is ``refl_raytrace``), with the largest measured mean
  |L - L_raytraced| and fallback fraction; ray-traced caustics as ms per frame at their ray count;
- foam (area foam, :mod:`warpwater.bench.foam_bench`): ms = c0 + c1 N^2 of a foam step and
  ms = c0 + c1 P of a spray step of P particles (``foam_step``, ``spray_step``);
- light in the water (area volume, :mod:`warpwater.bench.volume_bench`): per mode and steps
  (``fog``, ``shafts_N``, ``traced_N``) ms = c0 + c1 * megapixels of the whole frame and of what
  the mode adds over ``volume="deep"`` (clamped >= 0), both views' rows in one fit, with the
  error mean |L - L_traced(256 steps)| / mean L_traced per view (``error_above``,
  ``error_under``) and the worst of the two (``error``).

One section can be refitted into a committed table, the others kept as they are::

    python -m warpwater.bench.tables --rows volume_rows.json --only volume --out warpwater/bench/tables/cpu.json
"""

import argparse
import json
import os
import time

import numpy as np

from ...core import WarpwaterError, atomic_output, resolve_device

TABLE_DIR = os.path.dirname(os.path.abspath(__file__))
TABLE_VERSION = 1
SECTIONS = ("waves", "ocean", "bodies", "stability", "render", "volume", "foam")
"""A table's fitted sections (besides ``version`` and ``meta``); ``--only`` takes these names."""


def _fit(x, y):
    """Least-squares ms = c0 + c1 x with c0, c1 >= 0 (the intercept is dropped if negative)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) >= 2 and np.ptp(x) > 0:
        c1, c0 = np.polyfit(x, y, 1)
        if c0 >= 0 and c1 > 0:
            return float(c0), float(c1)
    c1 = float(np.sum(x * y) / max(np.sum(x * x), 1e-30))
    return 0.0, max(c1, 1e-12)


def growth_exponent(sizes, ms) -> float:
    """Fitted p in ms ~ size^p (log-log least squares)."""
    s, m = np.log(np.asarray(sizes, float)), np.log(np.asarray(ms, float))
    return float(np.polyfit(s, m, 1)[0]) if len(s) >= 2 and np.ptp(s) > 0 else float("nan")


def build_table(rows, stability=None, lookup=None, meta=None) -> dict:
    """Fit the planner's cost/error table from bench rows, stability sections and an optional
    ocean lookup measurement ``{"ms": .., "points": .., "cascades": ..}``."""
    by_case = {}
    for r in rows:
        by_case.setdefault((r["area"], r["case"]), []).append(r)
    table = {"version": TABLE_VERSION, "meta": meta or {}, "waves": {}, "ocean": {}, "bodies": {}, "stability": {}}
    for case in ("sines", "sines_sharp_warp", "gerstner"):
        g = by_case.get(("waves", case))
        if not g:
            continue
        c0, c1 = _fit([r["size"] * r["quality"] for r in g], [r["ms"] for r in g])
        table["waves"][case] = {"c0_ms": c0, "ms_per_point_wave": c1, "error": max(r["error"] for r in g),
                                "max_waves": max(r["quality"] for r in g), "rows": len(g)}
    ocean = [r for (a, _), g in by_case.items() if a == "ocean" for r in g]
    if ocean:
        work = [(r["size"] // r["quality"] ** 2) * r["quality"] ** 2 * np.log2(r["quality"]) for r in ocean]
        c0, c1 = _fit(work, [r["ms"] for r in ocean])
        table["ocean"] = {"c0_ms": c0, "ms_per_cascade_n2logn": c1, "error": max(r["error"] for r in ocean),
                          "sizes": sorted({r["quality"] for r in ocean}),
                          "growth_exponent_n": growth_exponent([r["quality"] for r in ocean if r["size"] == r["quality"] ** 2],
                                                               [r["ms"] for r in ocean if r["size"] == r["quality"] ** 2])}
    if lookup:
        table["ocean"]["ms_per_point_cascade"] = lookup["ms"] / (lookup["points"] * lookup["cascades"])
    elif "sines" in table["waves"]:  # no measurement: ~4 waves' worth per cascade (bilinear of 3 maps)
        table["ocean"]["ms_per_point_cascade"] = 4.0 * table["waves"]["sines"]["ms_per_point_wave"]
        table["ocean"]["lookup_estimated"] = True
    bodies = [r for c in ("sines", "gerstner") for r in by_case.get(("bodies", c), [])]
    if bodies:
        c0, c1 = _fit([r["size"] * r["quality"] for r in bodies], [r["ms"] for r in bodies])
        table["bodies"] = {"c0_ms": c0, "ms_per_sample": c1, "error": max(r["error"] for r in bodies)}
    table["render"] = _render_table(rows)
    volume = _volume_table(rows)
    if volume:  # a table without volume rows has no section (the planner then says it is unmeasured)
        table["volume"] = volume
    from ..foam_bench import table_section  # the foam field's and spray's steps (issue 21)

    foam = table_section(rows)
    if foam:  # likewise: no foam rows, no section
        table["foam"] = foam
    for sec in stability or ():
        if sec.get("rows"):
            table["stability"][sec["key"]] = {"columns": sec["columns"], "rows": sec["rows"]}
            if "onset" in sec:
                table["stability"][sec["key"]]["onset"] = sec["onset"]
    return table


def _render_table(rows) -> dict:
    """Per-pass cost fits and worst errors from the render bench rows (module docstring)."""
    groups, raytraced = {}, {}
    for r in rows:
        case = r.get("case", "")
        if r.get("area") != "render" or not (case.startswith("refl_") or case in ("refr_screen", "caustics_raytrace")):
            continue
        mpix = r["width"] * r["height"] / 1e6
        groups.setdefault(case, []).append((mpix, r["ms"], r["error"], r.get("fallback_fraction")))
        if case.startswith("refl_"):  # the ray-traced frame each pass is compared with, once per size
            raytraced[mpix] = (mpix, r["baseline_ms"], 0.0, 0.0)
    if raytraced:
        groups["refl_raytrace"] = list(raytraced.values())
    out = {}
    for case, g in groups.items():
        mpix, ms, err, fb = (np.array([x[k] if x[k] is not None else np.nan for x in g], dtype=float)
                             for k in range(4))
        if case == "caustics_raytrace":
            out[case] = {"ms": float(np.median(ms)), "error": float(np.nanmax(err)),
                         "rays": int(max(r["size"] for r in rows if r.get("case") == case))}
            continue
        c0, c1 = _fit(mpix, ms)
        out[case] = {"c0_ms": c0, "ms_per_mpix": c1, "error": float(np.nanmax(err)),
                     "fallback_fraction": float(np.nanmax(fb)) if np.any(np.isfinite(fb)) else 0.0,
                     "max_mpix": float(mpix.max())}
    return out


def _volume_table(rows) -> dict:
    """Per volumetric mode and step count: cost fits on megapixels (both views' rows together)
    and the error per view (module docstring). Keys ``fog``, ``shafts_<N>``, ``traced_<N>``, and
    ``<mode>_r<k>_<N>`` for rows marched at 1/k resolution (``resolution`` k)."""
    groups = {}
    for r in rows:
        if r.get("area") != "volume":
            continue
        name, _, view = r["case"].rpartition("_")
        mode = name.split("_r")[0]
        steps = 1 if mode == "fog" else int(r["quality"])
        res = int(r.get("volume_resolution", 1))
        key = "fog" if mode == "fog" else f"{name}_{steps}"
        groups.setdefault(key, (mode, steps, res, []))[3].append((view, r))
    out = {}
    for key, (mode, steps, res, g) in sorted(groups.items(), key=lambda kv: kv[1][:3]):
        mpix = [r["width"] * r["height"] / 1e6 for _, r in g]
        c0, c1 = _fit(mpix, [r["ms"] for _, r in g])
        a0, a1 = _fit(mpix, [max(r["added_ms"], 0.0) for _, r in g])
        entry = {"mode": mode, "steps": steps, "resolution": res, "c0_ms": c0, "ms_per_mpix": c1, "added_c0_ms": a0,
                 "added_ms_per_mpix": a1, "max_mpix": float(max(mpix)), "rows": len(g)}
        for view in sorted({v for v, _ in g}):
            entry[f"error_{view}"] = float(max(r["error"] for v, r in g if v == view))
        entry["error"] = float(max(r["error"] for _, r in g))
        out[key] = entry
    return out


def measure_lookup(device=None, points=1 << 16, cascades=2, repeats=5) -> dict:
    """Time ``SpectralOcean.evaluate`` (bilinear cascade lookups) on ``points`` random points."""
    import warp as wp

    from ...waves.ocean import SpectralOcean
    from ...waves.spectrum import Spectrum
    from ..timing import time_ms

    device = resolve_device(device)
    ocean = SpectralOcean(Spectrum("jonswap", wind_speed=10.0, fetch=1e5), resolution=64,
                          patch_sizes=(400.0, 53.0)[:cascades], device=device)
    ocean.update(1.0)
    xz = wp.array(np.random.default_rng(0).uniform(-500, 500, (points, 2)).astype(np.float32), dtype=wp.vec2,
                  device=device)
    out = ocean.evaluate(xz, 1.0, device=device)
    ms = time_ms(lambda: ocean.evaluate(xz, 1.0, device=device, out=out), device, repeats)
    return {"ms": ms, "points": points, "cascades": cascades}


def measure_table(device=None, quick=False, repeats=3) -> dict:
    """Run the waves, ocean, bodies, render and volume benches, the stability report and the
    lookup timing; fit."""
    from .. import bodies_bench, ocean_bench, render_bench, volume_bench, waves_bench
    from ..runner import run_metadata
    from ..stability import run_stability

    device = resolve_device(device)
    t0 = time.perf_counter()
    rows = []
    for mod, q in ((waves_bench, quick), (ocean_bench, quick), (bodies_bench, True), (render_bench, quick),
                   (volume_bench, quick)):
        rows += mod.run(device=device, repeats=repeats, quick=q)
    table = build_table(rows, run_stability(device, quick=quick), measure_lookup(device),
                        run_metadata(device) | {"quick": quick})
    table["meta"]["seconds"] = time.perf_counter() - t0
    return table


def default_table_path(device_kind: str = "cpu") -> str:
    return os.path.join(TABLE_DIR, f"{'gpu' if device_kind in ('gpu', 'cuda') else 'cpu'}.json")


def load_table(path_or_kind: str = "cpu") -> dict:
    """A table from a JSON path, or the shipped one for ``"cpu"`` / ``"gpu"`` (the CPU table
    stands in for a GPU until ``gpu.json`` is measured; ``meta.stand_in`` says so)."""
    path = path_or_kind
    stand_in = False
    if path_or_kind in ("cpu", "gpu", "cuda"):
        path = default_table_path(path_or_kind)
        if not os.path.exists(path) and path_or_kind != "cpu":
            path, stand_in = default_table_path("cpu"), True
    try:
        with open(path) as f:
            table = json.load(f)
    except (OSError, ValueError) as exc:
        raise WarpwaterError(f"planner table {path!r} cannot be read: {exc}") from None
    if table.get("version") != TABLE_VERSION:
        raise WarpwaterError(f"planner table {path!r} has version {table.get('version')!r}, expected {TABLE_VERSION}")
    table.setdefault("meta", {})["stand_in"] = stand_in
    table["meta"]["path"] = path
    return table


def write_table(table, path) -> None:
    with atomic_output(path, "--out") as tmp:
        with open(tmp, "w") as f:
            json.dump(table, f, indent=1)


def merge_sections(path, row_paths, sections, device=None) -> dict:
    """Refit ``sections`` from the bench results ``row_paths`` and write them into the table at
    ``path``, its other sections and meta kept (``meta.refits`` records where each refitted
    section came from). The stability report runs only for ``stability``, the lookup timing only
    for ``ocean``. A section the rows do not give raises (the table is left as it was)."""
    from ..report import load_rows

    table = load_table(path)
    for key in ("path", "stand_in"):  # added by load_table, not part of the file
        table["meta"].pop(key, None)
    rows, metas = load_rows(row_paths)
    stability = lookup = None
    if "stability" in sections:
        from ..stability import run_stability

        stability = run_stability(device)
    if "ocean" in sections:
        lookup = measure_lookup(device)
    fitted = build_table(rows, stability, lookup)
    rows_meta = dict(metas[0]) if metas else {}
    for sec in sections:
        if not fitted.get(sec):
            raise WarpwaterError(f"--only {sec}: the rows in {', '.join(map(str, row_paths))} give no {sec!r} section")
        table[sec] = fitted[sec]
        names = [os.path.basename(str(r)) for r in row_paths]
        table["meta"].setdefault("refits", {})[sec] = rows_meta | {"rows": names}
    write_table(table, path)
    return table


def main(argv=None):
    import logging

    import warp as wp

    p = argparse.ArgumentParser(description="Measure the planner's cost/error table (see module docstring).")
    p.add_argument("--device", default=None)
    p.add_argument("--out", default=default_table_path("cpu"))
    p.add_argument("--quick", action="store_true")
    p.add_argument("--rows", nargs="*", default=None, help="fit from these `warpwater bench --json` files")
    p.add_argument("--only", nargs="+", choices=SECTIONS, default=None, metavar="SECTION",
                   help="with --rows: refit only these sections (" + ", ".join(SECTIONS) + ") and merge them into "
                        "the existing table at --out, keeping its other sections and meta as they are")
    p.add_argument("--measure-on", default=None,
                   help="with --rows: device for the stability sections and the lookup timing (default --device; "
                        "e.g. cpu when the rows come from a GPU machine: the stability figures are float32 "
                        "arithmetic, the same on both; the lookup cost is then estimated)")
    args = p.parse_args(argv)
    wp.config.log_level = logging.WARNING
    if args.only is not None:
        if not args.rows:
            p.error("--only needs --rows (the bench results to refit the sections from)")
        if not os.path.exists(args.out):
            p.error(f"--only merges into the table at --out, and {args.out!r} does not exist")
        try:
            merge_sections(args.out, args.rows, args.only, args.measure_on or args.device)
        except WarpwaterError as exc:
            p.error(str(exc))
        print(f"refitted {', '.join(args.only)} in {args.out}")
        return
    if args.rows:
        from ..report import load_rows
        from ..runner import run_metadata
        from ..stability import run_stability

        rows, metas = load_rows(args.rows)
        where = args.measure_on or args.device
        same = args.measure_on is None or str(args.measure_on) == str(args.device)
        meta = dict(metas[0] if metas else run_metadata(args.device))
        if not same:
            meta["stability_device"] = str(where)
        table = build_table(rows, run_stability(where), measure_lookup(where) if same else None, meta)
    else:
        table = measure_table(args.device, args.quick)
    write_table(table, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
