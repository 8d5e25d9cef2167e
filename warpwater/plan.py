"""Planner: the cheapest water configuration that meets a scene's needs, from measured tables.

    plan(SceneNeeds(extent=30, camera_distance=15, wind_speed=2)).explain()
    plan_scene("usd_assets/ocean_spectral.usda", budget_ms=16).explain()
    warpwater plan SCENE.usda [--budget-ms X] [--error E] [--device cpu|cuda]

Sea state from the wind speed U [m/s] (Pierson-Moskowitz): peak angular frequency
omega_p = 0.877 g / U, peak wavelength L_p = 2 pi g / omega_p^2, significant height
H_s = 0.21 U^2 / g. The visible band of wavelengths is [lambda_lo, lambda_hi] with
lambda_hi = min(extent, 2 L_p) (the longest wind wave, 0.7 omega_p) and lambda_lo = max(8 pixel
footprints at the camera distance, L_p / 9) (3 omega_p; shorter waves carry < 1% of the energy
and are left to normal detail). The wave models, simplest first:

- ``flat``: U < 0.5 m/s (no visible waves);
- ``sines``: calm water (U < 3.4 m/s, Beaufort <= 2: no breaking crests), one wave per octave of
  the band plus one (fBm with frequency gain ~2, amplitude ~ wavelength);
- ``gerstner``: choppy crests, 2 waves per octave times the directions a wide sea needs
  (extent / (4 L_p), 1..16), valid while that count is <= the largest count benchmarked and
  U < 10.8 m/s (Beaufort 6 and up need whitecap foam, which only the spectral model carries);
- ``spectral``: choppy seas; cascades of N^2 FFTs covering lambda_lo / 2 up to a top patch of
  min(extent, 4 L_p), >= 2 cascades when the water is at least one patch wide (the stability report measures one cascade repeating exactly).

Among the valid models the cheapest by the measured cost (ms = fitted table, see
:mod:`warpwater.bench.tables`) is chosen; its error is the benchmark's error against the float64
reference plus the float32 error at the water's farthest distance from the origin (measured in the
stability report). Body samples: the fewest per axis whose measured buoyancy error meets the bound.
Reflections: each pass is capable or not for the scene (a cubemap shows no moving or off-screen
objects; a planar mirror needs nearly flat water; SSR alone falls back to the sky where its ray
leaves the screen, which the table's measured fallback fraction must keep under 10 %; hybrid
SSR + probe shows no off-screen objects; ray tracing shows everything), and the cheapest capable
one by the measured per-megapixel cost at the image size is chosen. Caustics: a visible floor
gets ray-traced caustics on a GPU, the projected texture on a CPU. Light in the water
(:mod:`warpwater.plan_volume`): no scattering coefficient, the body colour ("deep", free); else
the cheapest measured volumetric mode within 5 % mean image error of traced single scattering
for the camera's side of the surface that fits what the simulation leaves of the budget.
Render-pass costs are reported beside the simulation cost (``render_ms``); the frame budget
applies to the simulation (and bounds the volume's added cost by what the simulation leaves).
"""

import dataclasses
import importlib
import importlib.util
import math
from dataclasses import dataclass, field

import numpy as np

from .core import GRAVITY, WarpwaterError, check_choice, check_int, check_positive, check_range
from .plan_volume import VOLUME_MAX_ERROR, _pct, choose_volume

WAVE_MODELS = ("flat", "sines", "gerstner", "spectral")
REFLECTIONS = ("cubemap", "ssr", "planar", "hybrid", "raytrace")
CAUSTICS = ("none", "texture", "raytrace")
FFT_SIZES = (64, 128, 256, 512)
MAX_CASCADES = 4
CALM_WIND = 3.4  # [m/s] upper end of Beaufort 2
WHITECAP_WIND = 10.8  # [m/s] Beaufort 6: white foam crests everywhere
STILL_WIND = 0.5  # [m/s]
DEFAULT_ERROR = 1e-2


def _available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def _has(module: str, name: str) -> bool:
    """``module`` exists and defines ``name`` (imported only when it exists)."""
    if not _available(module):
        return False
    try:
        return hasattr(importlib.import_module(module), name)
    except Exception:  # a half-installed optional module counts as unavailable
        return False


def reflection_availability() -> dict:
    """Which reflection methods exist in this install (by their module and entry point)."""
    return {"cubemap": _has("warpwater.render.probes", "ReflectionProbe") or _available("warpwater.render.environment"),
            "ssr": _has("warpwater.render.ssr", "screen_space_reflections"),
            "planar": _has("warpwater.render.planar", "PlanarReflection"),
            "hybrid": _has("warpwater.render.hybrid", "hybrid_reflections"),
            "raytrace": _available("warpwater.render.raytrace")}


def caustics_availability() -> dict:
    return {"none": True, "texture": _has("warpwater.render.caustics", "CausticsTexture"),
            "raytrace": _has("warpwater.render.caustics", "CausticsMap")}


@dataclass
class SceneNeeds:
    """What a scene needs from the water.

    Attributes:
        extent: largest side of the water [m].
        camera_distance: camera to the nearest water it must resolve [m].
        fov: horizontal field of view [deg].
        wind_speed: U [m/s] (sea state; 0 = still water).
        reflect_offscreen: objects outside the frame must appear in reflections.
        reflect_dynamic: moving objects (bodies, characters) must appear in reflections.
        bodies: floating bodies stepped every frame.
        budget_ms: frame budget for the water's simulation [ms], or None.
        error: relative height error bound (of the wave amplitude), or None (1e-2).
        device: ``"cpu"`` or ``"gpu"`` (which measured table applies).
        image_width: rendered width [px].
        image_height: rendered height [px] (None: 9/16 of the width).
        water_depth: depth to a visible floor [m] (inf: none; caustics only for a shallow floor).
        origin_distance: farthest water point from the world origin [m] (None: extent / sqrt 2).
        water_scattering: the water scatters light (a scattering coefficient is authored).
        camera_under_water: the camera is below the water's surface (god rays show most there).
        foam: the water has a foam field and spray (issue 21; :mod:`warpwater.plan_foam` sets the spray budget).
    """

    extent: float = 100.0
    camera_distance: float = 30.0
    fov: float = 60.0
    wind_speed: float = 5.0
    reflect_offscreen: bool = False
    reflect_dynamic: bool = False
    bodies: int = 0
    budget_ms: float | None = None
    error: float | None = None
    device: str = "cpu"
    image_width: int = 1280
    image_height: int | None = None
    water_depth: float = math.inf
    origin_distance: float | None = None
    water_scattering: bool = False
    camera_under_water: bool = False
    foam: bool = False

    @property
    def height(self) -> int:
        """Rendered height [px]: ``image_height``, else 9/16 of the width."""
        return self.image_height or round(self.image_width * 9 / 16)

    def validate(self) -> "SceneNeeds":
        check_positive("extent", self.extent)
        check_positive("camera_distance", self.camera_distance)
        check_range("fov", self.fov, 1.0, 170.0)
        check_range("wind_speed", self.wind_speed, 0.0, 60.0)
        check_int("bodies", self.bodies, 0)
        check_int("image_width", self.image_width, 16)
        if self.image_height is not None:
            check_int("image_height", self.image_height, 16)
        if self.budget_ms is not None:
            check_positive("budget_ms", self.budget_ms)
        if self.error is not None:
            check_range("error", self.error, 0.0, 1.0, lo_open=True)
        check_choice("device", self.device, ("cpu", "gpu", "cuda"))
        if not (self.water_depth > 0):
            raise WarpwaterError(f"water_depth must be > 0 [m] (inf for no visible floor), got {self.water_depth!r}")
        if self.origin_distance is not None:
            check_range("origin_distance", self.origin_distance, 0.0)
        return self


@dataclass
class Plan:
    """The chosen configuration, its measured cost and error, and why."""

    needs: SceneNeeds
    wave_model: str
    wave_count: int = 0
    grid_resolution: int = 2
    fft_resolution: int | None = None
    patch_sizes: tuple = ()
    reflection: str = "cubemap"
    reflection_available: bool = True
    caustics: str = "none"
    caustics_available: bool = True
    body_samples_per_axis: int = 0
    volume: str = "deep"
    """The renderer's ``volume`` mode (deep, fog, shafts, traced)."""
    volume_steps: int = 1
    """The renderer's ``volume_steps`` (samples per underwater segment; unused by deep and fog)."""
    volume_resolution: int = 1
    """The renderer's ``volume_resolution`` (first underwater segments marched at 1/k resolution)."""
    volume_error: float = 0.0
    """Measured mean image error of the volume mode vs traced single scattering (nan: unmeasured)."""
    cost_ms: dict = field(default_factory=dict)
    """Simulation cost per frame [ms] by part (waves, bodies): what the frame budget bounds."""
    render_ms: dict = field(default_factory=dict)
    """Measured cost [ms] of the chosen render passes (reflection, caustics, the volume's added cost)
    at the image size."""
    reflection_candidates: list = field(default_factory=list)
    volume_candidates: list = field(default_factory=list)
    error: float = 0.0
    """Relative height error of the waves (benchmark error + float32 error far from the origin)."""
    body_error: float = 0.0
    """Measured buoyancy force error of the chosen samples, |F - F_1000| / (rho g V)."""
    error_bound: float = DEFAULT_ERROR
    meets_budget: bool = True
    meets_error: bool = True
    candidates: list = field(default_factory=list)
    reasons: list = field(default_factory=list)
    sea: dict = field(default_factory=dict)
    table_source: str = ""
    spray_budget: int | None = None
    """Spray particle slots (``warpwater:spray_budget``) where the scene has spray (:mod:`warpwater.plan_foam`)."""

    @property
    def cascades(self) -> int:
        return len(self.patch_sizes)

    @property
    def total_ms(self) -> float:
        return float(sum(self.cost_ms.values()))

    def build_model(self, seed: int = 0, device=None):
        """The chosen wave model as a warpwater object (for running and checking it)."""
        from .waves import FlatWater, GerstnerWaves, SineWaves, SpectralOcean, Spectrum, fbm_waves

        u = max(self.needs.wind_speed, 1e-3)
        lo, hi = self.sea["lambda_lo"], self.sea["lambda_hi"]
        if self.wave_model == "flat":
            return FlatWater()
        if self.wave_model == "sines":  # frequency gain spans the band in wave_count waves
            f_gain = max((hi / lo) ** (1.0 / max(self.wave_count - 1, 1)), 1.01)
            # constant steepness k A per wave: amplitude ~ wavelength
            return SineWaves(fbm_waves(octaves=self.wave_count, wavelength=hi, amplitude=0.25 * max(self.sea["hs"], 1e-3),
                                       amplitude_gain=min(max(1.0 / f_gain, 0.05), 0.95), frequency_gain=f_gain,
                                       seed=seed))
        if self.wave_model == "gerstner":
            return GerstnerWaves.from_wind(wind_speed=u, count=self.wave_count, seed=seed, steepness=0.6)
        return SpectralOcean(Spectrum("jonswap", wind_speed=u, fetch=max(self.needs.extent, 1e3) * 10.0),
                             resolution=self.fft_resolution, patch_sizes=self.patch_sizes, seed=seed, device=device)

    def explain(self) -> str:
        n = self.needs
        s = self.sea
        lines = [f"Plan for {n.extent:g} m of water seen from {n.camera_distance:g} m (fov {n.fov:g} deg, "
                 f"{n.image_width} px), wind {n.wind_speed:g} m/s, {n.bodies} bodies, device {n.device}:",
                 f"  sea state: H_s = {s['hs']:.2f} m, L_p = {s['lp']:.1f} m, visible wavelengths "
                 f"{s['lambda_lo']:.2f}..{s['lambda_hi']:.1f} m",
                 f"  waves: {self.wave_model}" + self._wave_detail(),
                 f"  reflection: {self.reflection}" + ("" if self.reflection_available else " (not implemented yet)"),
                 f"  caustics: {self.caustics}" + ("" if self.caustics_available else " (not implemented yet)"),
                 f"  volume: {self.volume}" + (f", {self.volume_steps} steps" if self.volume in ("shafts", "traced")
                                               else "") +
                 (f", volume_resolution {self.volume_resolution}" if self.volume_resolution > 1 else "")]
        if n.bodies:
            lines.append(f"  bodies: {self.body_samples_per_axis}^3 = {self.body_samples_per_axis ** 3} samples each")
        cost = ", ".join(f"{k} {v:.2f}" for k, v in self.cost_ms.items())
        lines.append(f"  cost: {self.total_ms:.2f} ms per frame ({cost})" +
                     (f", budget {n.budget_ms:g} ms: {'met' if self.meets_budget else 'NOT met'}"
                      if n.budget_ms is not None else ""))
        if self.render_ms:
            lines.append(f"  render passes at {n.image_width} x {n.height}: " +
                         ", ".join(f"{k} {v:.2f} ms" for k, v in self.render_ms.items()))
        lines.append(f"  error: {self.error:.2e} of the wave amplitude" +
                     (f", buoyancy {self.body_error:.2e} of rho g V" if n.bodies else "") +
                     f", bound {self.error_bound:.1e}: {'met' if self.meets_error else 'NOT met'}")
        if self.candidates:
            lines.append("  candidates: " + "; ".join(
                f"{c['model']} {c['ms']:.2f} ms" + ("" if c["valid"] else f" (rejected: {c['why']})")
                for c in self.candidates))
        if self.reflection_candidates:
            lines.append("  reflection candidates: " + "; ".join(
                f"{c['method']} " + (f"{c['ms']:.2f} ms" if math.isfinite(c["ms"]) else "(cost not measured)") +
                ("" if c["valid"] else f" (rejected: {c['why']})") for c in self.reflection_candidates))
        if self.volume_candidates:
            lines.append("  volume candidates: " + "; ".join(
                f"{c['mode']}" + (f" {c['steps']}" if c["mode"] in ("shafts", "traced") else "") + " " +
                (f"{c['ms']:.2f} ms, error {_pct(c['error'])}" if math.isfinite(c["ms"]) else "(cost not measured)") +
                ("" if c["valid"] else f" (rejected: {c['why']})") for c in self.volume_candidates))
        lines += [f"  - {r}" for r in self.reasons]
        lines.append(f"  (measured table: {self.table_source})")
        return "\n".join(lines)

    def _wave_detail(self) -> str:
        if self.wave_model == "spectral":
            return (f", N = {self.fft_resolution}, {self.cascades} cascades (patches "
                    f"{', '.join(f'{p:g}' for p in self.patch_sizes)} m), grid {self.grid_resolution}^2")
        if self.wave_model in ("sines", "gerstner"):
            return f", {self.wave_count} waves, grid {self.grid_resolution}^2"
        return ""

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["cascades"] = self.cascades
        d["total_ms"] = self.total_ms
        return d


# --------------------------------------------------------------------------------------------
# planning


def sea_state(needs: SceneNeeds) -> dict:
    """H_s, L_p and the visible wavelength band (module docstring)."""
    u = needs.wind_speed
    footprint = 2.0 * needs.camera_distance * math.tan(math.radians(needs.fov) / 2.0) / needs.image_width
    if u < STILL_WIND:
        return {"hs": 0.0, "lp": 0.0, "footprint": footprint, "lambda_lo": 8 * footprint,
                "lambda_hi": 8 * footprint}
    omega_p = 0.877 * GRAVITY / u
    lp = 2.0 * math.pi * GRAVITY / omega_p ** 2
    hi = min(needs.extent, 2.0 * lp)
    lo = min(max(8.0 * footprint, lp / 9.0), hi)
    return {"hs": 0.21 * u * u / GRAVITY, "lp": lp, "footprint": footprint, "lambda_lo": lo, "lambda_hi": hi}


def _far_error(table, distance) -> float:
    """Measured float32 error at ``distance`` from the origin (log interpolation of the stability
    table; column 1 sines, 2 Gerstner, 3 FFT lookup); the worst of the three."""
    rows = table.get("stability", {}).get("far_precision", {}).get("rows")
    if not rows:
        return 0.0
    d = np.array([max(r[0], 1.0) for r in rows])
    e = np.array([max(r[1], r[2], r[3], 1e-12) for r in rows])
    return float(np.exp(np.interp(np.log(max(distance, 1.0)), np.log(d), np.log(e))))


def _grid(needs, sea) -> tuple[int, int]:
    """Vertices per side: 4 per shortest visible wavelength over the extent, at most one per
    2 x 2 pixels of the image (aspect 16:9)."""
    per_side = int(math.ceil(needs.extent / max(sea["lambda_lo"] / 4.0, 1e-3))) + 1
    cap = int(math.sqrt((needs.image_width / 2) * (needs.image_width * 9 / 16 / 2)))
    n = max(2, min(per_side, cap))
    return n, n * n


def _fft_config(needs, sea, table, points):
    """(ms, N, patch sizes) of the cheapest FFT configuration covering the band."""
    oc = table.get("ocean") or {}
    if "c0_ms" not in oc:  # a table without ocean rows
        return None
    top = min(needs.extent, 4.0 * max(sea["lp"], sea["lambda_lo"]))
    lo = max(sea["lambda_lo"] / 2.0, 0.05)  # the FFT resolves finer detail than the analytic sums
    best = None
    for n in FFT_SIZES:
        ratio = n / 8.0  # per cascade, 4 texels per shortest wave and no band overlap
        c = max(1, math.ceil(math.log(top / lo) / math.log(ratio) - 1e-9))
        if needs.extent >= top:
            c = max(c, 2)  # one cascade tiles visibly (stability report: correlation 1 at the period)
        if c > MAX_CASCADES:
            continue
        ratio_used = (top / lo) ** (1.0 / c) if c > 1 else ratio
        ratio_used = min(max(ratio_used, 1.7), n / 2 - 1)
        # incommensurate ratios so cascades do not share a period
        patches = tuple(float(f"{top / ratio_used ** i * (1.0 + 0.031 * i):.4g}") for i in range(c))
        ms = oc["c0_ms"] + oc["ms_per_cascade_n2logn"] * c * n * n * math.log2(n) + \
            oc["ms_per_point_cascade"] * points * c
        if best is None or ms < best[0]:
            best = (ms, n, patches)
    return best


def _short(path) -> str:
    path = str(path)
    i = path.rfind("warpwater/bench/tables/")
    return path[i:] if i >= 0 else path


def _body_samples(table, bound):
    """Cells per axis: the fewest whose measured force error on a steep sea (stability report:
    box cells, which carry boxes' buoyancy and every body's drag) meets the bound; returns
    (cells per axis, that error). Spheres, capsules and meshes float on their hull, whose
    tessellation the builder picks at any size from its own measured tables (``bodies/hull.py``:
    draft within 5 mm, heave period within 2.5%), not from this bound: their relative force error
    (``hull.relative_force_error()``, 9.8e-3 of rho g V at worst for radii 0.25..2 m, a 0.25 m
    capsule) is an absolute-draft goal, documented in docs/planner.md."""
    rows = table.get("stability", {}).get("body_sample_error", {}).get("rows") or [[2, 8, 0.0]]
    for per_axis, _, err in rows:
        if err <= bound:
            return int(per_axis), float(err)
    return int(rows[-1][0]), float(rows[-1][2])


TABLE_KINDS = ("cpu", "gpu", "cuda")


def check_table_file(path, name: str = "table") -> str:
    """Raise unless ``path`` holds a JSON object (a planner table); return the path. The version
    and sections are checked by :func:`warpwater.bench.tables.load_table`."""
    import json
    import os

    path = os.fspath(path)
    try:
        with open(path) as f:
            data = json.load(f)
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or " ".join(str(exc).split())
        raise WarpwaterError(f"{name} {path!r} cannot be read as JSON ({reason})") from None
    if not isinstance(data, dict):
        kind = {list: "a list", str: "a string", int: "a number", float: "a number", bool: "a boolean"}.get(
            type(data), "null")
        raise WarpwaterError(f"{name} {path!r} must hold a JSON object (a planner table from "
                             f"`python -m warpwater.bench.tables`), got {kind}")
    return path


def _plan_table(table, device: str) -> dict:
    """The table dict for :func:`plan`: ``table`` itself, the JSON file it names, or (None) the
    shipped table of ``device``."""
    import os

    from .bench.tables import load_table

    if table is None:
        table = "gpu" if device in ("gpu", "cuda") else "cpu"
    if isinstance(table, (str, os.PathLike)):
        if os.fspath(table) not in TABLE_KINDS:
            check_table_file(table)
        table = load_table(os.fspath(table))
    if not isinstance(table, dict):
        raise WarpwaterError(f"table must be a planner table (a dict or a JSON file path), got {type(table).__name__}")
    return table


def plan(needs: SceneNeeds, table=None) -> Plan:
    """Choose the cheapest configuration meeting ``needs`` (module docstring) from ``table`` (a dict
    from :func:`warpwater.bench.tables.load_table`, a path, or None for the shipped table of
    ``needs.device``)."""
    needs = needs.validate()
    table = _plan_table(table, needs.device)
    bound = DEFAULT_ERROR if needs.error is None else float(needs.error)
    sea = sea_state(needs)
    u = needs.wind_speed
    grid_n, points = _grid(needs, sea)
    far = needs.extent / math.sqrt(2.0) if needs.origin_distance is None else needs.origin_distance
    far_err = _far_error(table, far)
    reasons = []
    octaves = max(1, math.ceil(math.log2(max(sea["lambda_hi"] / sea["lambda_lo"], 1.0)) - 1e-9)) \
        if sea["lp"] else 0
    directions = int(min(max(math.ceil(needs.extent / (4.0 * sea["lp"])), 1), 16)) if sea["lp"] else 0
    waves = table.get("waves", {})
    candidates = []

    def analytic(case, count):
        w = waves.get(case)
        if w is None:
            return math.inf, 1.0
        return w["c0_ms"] + w["ms_per_point_wave"] * points * count, w["error"]

    # flat
    candidates.append({"model": "flat", "ms": 0.0, "error": 0.0, "valid": u < STILL_WIND,
                       "why": f"wind {u:g} m/s >= {STILL_WIND} m/s makes visible waves", "count": 0})
    # sines
    n_sines = max(2, octaves + 1)
    ms, err = analytic("sines", n_sines)
    candidates.append({"model": "sines", "ms": ms, "error": err + far_err, "count": n_sines,
                       "valid": STILL_WIND <= u < CALM_WIND,
                       "why": f"wind {u:g} m/s >= {CALM_WIND} m/s gives breaking, choppy crests sines cannot shape"})
    # gerstner
    n_g = max(2, 2 * octaves * directions)
    max_g = waves.get("gerstner", {}).get("max_waves", 64)
    ms, err = analytic("gerstner", n_g)
    candidates.append({"model": "gerstner", "ms": ms, "error": err + far_err, "count": n_g,
                       "valid": CALM_WIND <= u < WHITECAP_WIND and n_g <= max_g,
                       "why": ("calm water needs no choppy crests" if u < CALM_WIND else
                               f"wind {u:g} m/s >= {WHITECAP_WIND} m/s (Beaufort 6) needs whitecap foam from the "
                               f"Jacobian, which only the spectral model carries" if u >= WHITECAP_WIND else
                               f"{n_g} waves ({octaves} octaves x 2 x {directions} directions) exceed the "
                               f"{max_g} benchmarked")})
    # spectral
    fft = _fft_config(needs, sea, table, points) if sea["lp"] else None
    oc_err = table.get("ocean", {}).get("error", 1.0)
    candidates.append({"model": "spectral", "ms": fft[0] if fft else math.inf, "error": oc_err + far_err,
                       "count": 0, "valid": fft is not None and u >= CALM_WIND,
                       "why": "calm water is modelled more simply by sines" if u < CALM_WIND else
                       "no FFT configuration within 4 cascades" if "c0_ms" in table.get("ocean", {}) else
                       "the measured table has no FFT ocean costs"})
    valid = [c for c in candidates if c["valid"]]
    if not valid:
        raise WarpwaterError(f"no wave model fits wind_speed = {u:g} m/s and extent = {needs.extent:g} m: " +
                             "; ".join(f"{c['model']}: {c['why']}" for c in candidates))
    valid.sort(key=lambda c: c["ms"])
    best = valid[0]
    for c in candidates:
        if c["valid"] and c is not best:
            c["valid"], c["why"] = False, f"costs more than {best['model']}"
    p = Plan(needs=needs, wave_model=best["model"], wave_count=best["count"], grid_resolution=grid_n,
             candidates=[{k: c[k] for k in ("model", "ms", "error", "valid", "why")} for c in candidates],
             sea=sea, error_bound=bound, table_source=_short(table.get("meta", {}).get("path", "in-memory")) +
             (" (CPU table standing in for a GPU)" if table.get("meta", {}).get("stand_in") else ""))
    p.cost_ms["waves"] = best["ms"]
    p.error = best["error"]
    if best["model"] == "spectral":
        p.fft_resolution, p.patch_sizes = fft[1], fft[2]
        reasons.append(f"spectral: {len(fft[2])} cascades of N = {fft[1]} cover {sea['lambda_lo'] / 2:.2f}.."
                       f"{fft[2][0]:.0f} m; the cheapest N by the fitted cost")
    if best["model"] in ("sines", "gerstner"):
        reasons.append(f"{best['model']}: {octaves} octaves of visible wavelengths, " +
                       (f"2 waves per octave x {directions} directions" if best["model"] == "gerstner"
                        else "one wave per octave + 1"))
    reasons.append(f"float32 error at {far:.0f} m from the origin: {far_err:.1e} (stability report)")
    # bodies
    if needs.bodies:
        per_axis, berr = _body_samples(table, bound)
        p.body_samples_per_axis = per_axis
        b = table.get("bodies", {"c0_ms": 0.0, "ms_per_sample": 0.0})
        p.cost_ms["bodies"] = b["c0_ms"] + b["ms_per_sample"] * needs.bodies * per_axis ** 3
        p.body_error = berr
        reasons.append(f"bodies: {per_axis}^3 samples, measured buoyancy error {berr:.1e} <= bound")
        from .bodies.hull import default_accuracy

        draft, period = default_accuracy()
        reasons.append(f"bodies: spheres, capsules and meshes float on hulls tessellated by their size "
                       f"(measured, radius 0.25..2 m: draft within {draft * 1e3:.1f} mm, heave period "
                       f"within {period:.1%}; meshes exact)")
    # reflections
    mpix = needs.image_width * needs.height / 1e6
    cands = _reflection_candidates(needs, table, u < CALM_WIND, mpix)
    chosen = min((c for c in cands if c["valid"]), key=lambda c: c["ms"])
    p.reflection, p.reflection_available = chosen["method"], True
    for c in cands:
        if c["valid"] and c is not chosen:
            c["valid"], c["why"] = False, f"costs more than {chosen['method']}"
    p.reflection_candidates = cands
    if math.isfinite(chosen["ms"]):
        p.render_ms["reflection"] = chosen["ms"]
    reasons.append(f"reflection: {chosen['method']}, the cheapest pass that shows what must reflect"
                   + (f" ({chosen['ms']:.2f} ms at {mpix:.2f} Mpx, mean |L - L_raytraced| {chosen['error']:.1e})"
                      if math.isfinite(chosen["ms"]) else ""))
    # caustics
    cav = caustics_availability()
    if needs.water_depth <= 2.0 * max(sea["hs"], 0.5) + 8.0:
        p.caustics = "raytrace" if needs.device in ("gpu", "cuda") else "texture"
        reasons.append(f"caustics: a floor {needs.water_depth:g} m down is visible -> {p.caustics}")
        ct = table.get("render", {}).get("caustics_raytrace")
        if p.caustics == "raytrace" and ct:
            p.render_ms["caustics"] = ct["ms"]
    else:
        p.caustics = "none"
    p.caustics_available = cav[p.caustics]
    if needs.budget_ms is not None and p.total_ms > needs.budget_ms:
        _fit_budget(p, table, points)
    # light in the water: after the grid fits, against what the simulation leaves of the budget
    vol = choose_volume(needs, table, mpix, None if needs.budget_ms is None else needs.budget_ms - p.total_ms)
    p.volume_resolution = vol.get("resolution", 1)
    p.volume, p.volume_steps, p.volume_error, p.volume_candidates = vol["mode"], vol["steps"], vol["error"], \
        vol["candidates"]
    if vol["mode"] != "deep" and math.isfinite(vol["ms"]):
        p.render_ms["volume"] = vol["ms"]
    reasons.append(vol["reason"])
    if needs.foam:  # foam field and spray (issue 21)
        from .plan_foam import choose_foam

        fo = choose_foam(table, None if needs.budget_ms is None else needs.budget_ms - p.total_ms)
        p.spray_budget = fo["spray_budget"]
        p.cost_ms.update({k: fo[f"{k}_ms"] for k in ("foam", "spray") if math.isfinite(fo[f"{k}_ms"])})
        reasons.append(fo["reason"])
    p.meets_budget = needs.budget_ms is None or p.total_ms <= needs.budget_ms
    p.meets_error = p.error <= bound and p.body_error <= bound
    if not p.meets_error:
        reasons.append("error bound not met: float32 positions far from the origin limit it (stability report); "
                       "rebase world x, z near the camera")
    if not p.meets_budget:
        reasons.append("budget not met even at the coarsest grid; use a GPU table or a smaller extent")
    p.reasons = reasons
    return p


REFLECTION_CASES = {"cubemap": "refl_cubemap", "planar": "refl_planar", "ssr": "refl_ssr", "hybrid": "refl_hybrid",
                    "raytrace": "refl_raytrace"}
"""Reflection method -> its row in the measured table's ``render`` section."""

SSR_MAX_FALLBACK = 0.1
"""SSR alone is a candidate only if at most this fraction of reflective pixels fell back to the sky."""


def _reflection_candidates(needs: SceneNeeds, table, calm: bool, mpix: float) -> list:
    """Every reflection method with its measured cost at ``mpix`` megapixels and why it can or
    cannot show what the scene must reflect (module docstring). Unmeasured costs are inf, so a
    measured capable pass wins; ray tracing is always capable."""
    avail = reflection_availability()
    render = table.get("render", {})
    out = []
    for name in ("cubemap", "planar", "ssr", "hybrid", "raytrace"):
        row = render.get(REFLECTION_CASES[name])
        ms = row["c0_ms"] + row["ms_per_mpix"] * mpix if row else math.inf
        why = None
        if not avail[name]:
            why = "not in this install"
        elif name == "cubemap" and (needs.reflect_dynamic or needs.reflect_offscreen):
            why = "a cubemap holds the sky and static surroundings, not moving or off-screen objects"
        elif name == "planar" and not (calm and needs.extent <= 500.0):
            why = f"a planar mirror needs nearly flat water (wind < {CALM_WIND} m/s, extent <= 500 m)"
        elif name == "ssr" and needs.reflect_offscreen:
            why = "screen space holds no off-screen objects"
        elif name == "ssr":
            fb = row.get("fallback_fraction") if row else None
            if fb is None or fb > SSR_MAX_FALLBACK:
                why = ("alone it shows only the sky where its ray leaves the screen" +
                       (f" ({fb:.0%} of reflective pixels in the benchmark)" if fb is not None else "") +
                       "; hybrid adds a probe")
        elif name == "hybrid" and needs.reflect_offscreen:
            why = "neither SSR nor a probe captured once shows moving off-screen objects"
        out.append({"method": name, "ms": ms, "error": row["error"] if row else math.nan,
                    "valid": why is None, "why": why or ""})
    return out


def _fit_budget(p: Plan, table, points):
    """Coarsen the grid (4x fewer vertices per step, at most 3 steps) until the cost fits."""
    for _ in range(3):
        if p.total_ms <= p.needs.budget_ms or p.grid_resolution <= 17:
            break
        p.grid_resolution = max(17, p.grid_resolution // 2)
        points = p.grid_resolution ** 2
        if p.wave_model in ("sines", "gerstner"):
            w = table["waves"][p.wave_model]
            p.cost_ms["waves"] = w["c0_ms"] + w["ms_per_point_wave"] * points * p.wave_count
        elif p.wave_model == "spectral":
            oc = table["ocean"]
            n, c = p.fft_resolution, p.cascades
            p.cost_ms["waves"] = oc["c0_ms"] + oc["ms_per_cascade_n2logn"] * c * n * n * math.log2(n) + \
                oc["ms_per_point_cascade"] * points * c
        p.reasons.append(f"budget: grid coarsened to {p.grid_resolution}^2")


__all__ = ["CAUSTICS", "Plan", "REFLECTIONS", "SceneNeeds", "TABLE_KINDS", "VOLUME_MAX_ERROR", "WAVE_MODELS",
           "caustics_availability", "check_table_file", "plan", "reflection_availability", "sea_state"]
