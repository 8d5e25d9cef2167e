"""Dynamic-wave inputs authored in USD: moving volume sources, timed impulses and a follow target
(issue 17, point 5; docs/usd-schema.md, "Dynamic waves").

- A **moving source** is any Xformable prim with ``warpwater:source_volume`` V [m^3] and
  ``warpwater:source_radius`` a [m] (optional ``warpwater:source_foam`` [1/s], hull foam, and
  ``warpwater:source_ramp`` [s], the time over which V grows in). Its world position at time t is
  the prim's local-to-world translation at time code t * timeCodesPerSecond (``UsdGeom.XformCache``,
  so time samples are interpolated as USD interpolates them), in warpwater's frame (Y up, metres).
- **Impulses** on a water prim whose model has a dynamic layer: ``warpwater:impulse_times`` [s],
  ``impulse_points`` (x, z) [m], ``impulse_radii`` [m], ``impulse_strengths`` [m] (equal lengths):
  Gaussian height bumps strength exp(-r^2 / radius^2), each added when the layer's state time first
  reaches its time.
- **Follow**: the relationship ``warpwater:follow`` on the water prim names one Xformable prim;
  the layer's grid recentres on its world (x, z) + ``warpwater:follow_offset`` (x, z) [m].
- **Coupling** of the floating bodies over the water (``CoupledStep``): ``warpwater:coupling_strength``
  in [0, 1] (default 1), ``coupling_spread`` [cells] >= 0.5 (default 1), ``coupling_hull_foam``
  [1/m] >= 0 (default 0).

Host-side reading and checking only (numpy, pxr where used); the scene driver is
``warpwater.scene_dynamic``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import WarpwaterError, check_finite, check_positive, check_range
from .usd_conventions import NAMESPACE
from .usd_units import SOURCE_UNITS, close_names, _scale

IMPULSE_ATTRIBUTES = ("impulse_times", "impulse_points", "impulse_radii", "impulse_strengths")
COUPLING_ATTRIBUTES = {"coupling_strength": ("strength", 0.0, 1.0, ""), "coupling_spread": ("spread", 0.5, None, " [cells]"),
                       "coupling_hull_foam": ("hull_foam", 0.0, None, " [1/m]")}
"""``warpwater:`` name -> (``CoupledStep`` argument, lower bound, upper bound, unit) of the coupling settings."""
WATER_INPUT_ATTRIBUTES = (*IMPULSE_ATTRIBUTES, "follow_offset", *COUPLING_ATTRIBUTES)
"""``warpwater:`` attributes of a water prim that feed its dynamic layer (not the wave model)."""
FOLLOW_RELATIONSHIP = f"{NAMESPACE}:follow"
SOURCE_ATTRIBUTES = tuple(SOURCE_UNITS)


@dataclass
class Impulses:
    """Timed height impulses (arrays of equal length K): times [s], points (K, 2) (x, z) [m],
    radii [m] > 0, strengths [m]."""

    times: np.ndarray
    points: np.ndarray
    radii: np.ndarray
    strengths: np.ndarray


class PrimTrack:
    """World (x, z) [m] of a prim's origin at time t [s]: the translation of its local-to-world
    matrix at time code t * timeCodesPerSecond (``UsdGeom.XformCache``: USD's interpolation of the
    time samples of every xformOp on the prim and its ancestors), in warpwater's world frame."""

    def __init__(self, stage, path: str, units):
        self.stage, self.path, self.units = stage, str(path), units

    def _usd_matrix(self, t: float) -> np.ndarray:
        """The prim's local-to-world matrix at time code t * timeCodesPerSecond, in the stage's units."""
        from pxr import Usd, UsdGeom

        code = Usd.TimeCode(float(t) * self.units.time_codes_per_second)
        prim = self.stage.GetPrimAtPath(self.path)
        return np.array(UsdGeom.XformCache(code).GetLocalToWorldTransform(prim), dtype=np.float64)

    def world_matrix(self, t: float) -> np.ndarray:
        return self.units.world(self._usd_matrix(t))

    def frame_matrix(self, t: float) -> np.ndarray:
        """The prim's frame at t for points in warpwater axes and metres (``StageUnits.frame``),
        as a scenery mesh's ``local_to_world``."""
        return self.units.frame(self._usd_matrix(t))

    def __call__(self, t: float) -> np.ndarray:
        m = self.world_matrix(t)
        p = np.array([m[3, 0], m[3, 2]], dtype=np.float64)
        if not np.all(np.isfinite(p)):
            raise WarpwaterError(f"USD prim {self.path}: its world position at t = {t!r} s is not finite ({p})")
        return p

    def time_codes(self) -> list[float]:
        """Time codes of every xformOp time sample of the prim and its ancestors (sorted)."""
        from pxr import UsdGeom

        codes = set()
        prim = self.stage.GetPrimAtPath(self.path)
        while prim and prim.IsValid() and not prim.IsPseudoRoot():
            if prim.IsA(UsdGeom.Xformable):
                codes.update(UsdGeom.Xformable(prim).GetTimeSamples())
            prim = prim.GetParent()
        return sorted(codes)


@dataclass
class SourceSpec:
    """A moving volume source read from a prim (module docstring)."""

    prim_path: str
    track: PrimTrack
    volume: float
    """V [m^3] > 0."""
    radius: float
    """a [m] > 0."""
    foam: float = 0.0
    """Hull foam rate [1/s] >= 0."""
    ramp: float = 0.0
    """Seconds over which V grows in (0: at the first step)."""


@dataclass
class WaterInputs:
    """What a water prim feeds its dynamic layer besides the model's parameters."""

    impulses: Impulses | None = None
    follow: PrimTrack | None = None
    follow_offset: tuple[float, float] = (0.0, 0.0)
    sources: list = field(default_factory=list)
    """:class:`SourceSpec` of the moving sources over this water (``scene_dynamic.attach_inputs``)."""
    coupling: dict = field(default_factory=dict)
    """``CoupledStep`` keyword arguments (strength, spread, hull_foam) for the bodies over this water."""


def _attr(where: str, name: str) -> str:
    return f"{where}: {NAMESPACE}:{name}"


def pop_water_inputs(attrs: dict, where: str) -> tuple[dict, WaterInputs]:
    """Split a water prim's attributes (already in metres) into the model's and a
    :class:`WaterInputs` (impulses checked: equal lengths, finite, radii > 0; follow_offset a
    finite (x, z)); the follow relationship is read by :func:`read_follow`."""
    attrs = dict(attrs)
    got = {k: attrs.pop(k) for k in WATER_INPUT_ATTRIBUTES if k in attrs}
    inputs = WaterInputs()
    imp = {k: got[k] for k in IMPULSE_ATTRIBUTES if k in got}
    if imp:
        missing = [k for k in IMPULSE_ATTRIBUTES if k not in imp]
        if missing:
            raise WarpwaterError(f"{where}: impulses need all of {', '.join(f'{NAMESPACE}:{k}' for k in IMPULSE_ATTRIBUTES)}"
                                 f"; missing {', '.join(f'{NAMESPACE}:{k}' for k in missing)}")
        times = check_finite(_attr(where, "impulse_times"), imp["impulse_times"]).reshape(-1)
        pts = check_finite(_attr(where, "impulse_points"), imp["impulse_points"])
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise WarpwaterError(f"{_attr(where, 'impulse_points')} must be (x, z) pairs [m] (double2[]), "
                                 f"got shape {pts.shape}")
        radii = check_positive(_attr(where, "impulse_radii"), imp["impulse_radii"]).reshape(-1)
        strengths = check_finite(_attr(where, "impulse_strengths"), imp["impulse_strengths"]).reshape(-1)
        k = len(times)
        for name, a in (("impulse_points", pts), ("impulse_radii", radii), ("impulse_strengths", strengths)):
            if len(a) != k:
                raise WarpwaterError(f"{_attr(where, name)} has {len(a)} entries but {NAMESPACE}:impulse_times "
                                     f"has {k}; every impulse array needs one entry per impulse")
        order = np.argsort(times, kind="stable")
        inputs.impulses = Impulses(times[order], pts[order], radii[order], strengths[order])
    for name, (arg, lo, hi, unit) in COUPLING_ATTRIBUTES.items():
        if name in got:
            v = check_range(_attr(where, name) + unit, got[name], lo, hi)
            if v.ndim != 0:
                raise WarpwaterError(f"{_attr(where, name)} must be a single number, got shape {v.shape}")
            inputs.coupling[arg] = float(v)
    if "follow_offset" in got:
        off = check_finite(_attr(where, "follow_offset"), got["follow_offset"]).reshape(-1)
        if off.shape != (2,):
            raise WarpwaterError(f"{_attr(where, 'follow_offset')} must be one (x, z) [m] (double2), "
                                 f"got {off.shape[0]} numbers")
        inputs.follow_offset = (float(off[0]), float(off[1]))
    return attrs, inputs


def split_water_inputs(model_name: str, attrs: dict, where: str) -> tuple[dict, WaterInputs | None]:
    """:func:`pop_water_inputs` for a model with a dynamic layer; (attrs, None) for any other (its
    model then refuses these names as unknown)."""
    from .usd_units import has_dynamic_layer

    if not has_dynamic_layer(model_name, attrs):
        return attrs, None
    return pop_water_inputs(attrs, where)


def read_follow(stage, water_path: str, units) -> PrimTrack | None:
    """The :class:`PrimTrack` of the prim named by the water prim's ``warpwater:follow``
    relationship, or None; a missing or non-Xformable target, or more than one, is refused."""
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(water_path)
    rel = prim.GetRelationship(FOLLOW_RELATIONSHIP)
    where = f"USD prim {water_path}: {FOLLOW_RELATIONSHIP}"
    if not rel or not rel.HasAuthoredTargets():
        if prim.HasAttribute(FOLLOW_RELATIONSHIP):
            raise WarpwaterError(f"{where} must be a relationship (rel {FOLLOW_RELATIONSHIP} = </World/Boat>), "
                                 "not an attribute")
        return None
    targets = rel.GetTargets()
    if len(targets) != 1:
        raise WarpwaterError(f"{where} must name exactly one prim, got {len(targets)}: "
                             f"{', '.join(map(str, targets)) or 'none'}")
    target = stage.GetPrimAtPath(targets[0])
    if not target or not target.IsValid():
        raise WarpwaterError(f"{where} names {targets[0]}, which does not exist on the stage")
    if not target.IsA(UsdGeom.Xformable):
        raise WarpwaterError(f"{where} names {targets[0]}, a {target.GetTypeName() or 'typeless prim'}, "
                             "which is not Xformable (it has no position to follow)")
    track = PrimTrack(stage, str(targets[0]), units)
    for code in track.time_codes() or [0.0]:
        track(code / units.time_codes_per_second)  # every authored sample gives a finite position
    return track


def _source_value(prim, name: str, where: str):
    from .usd_conventions import python_attribute_value

    attr = prim.GetAttribute(f"{NAMESPACE}:{name}")
    if not attr or not attr.HasAuthoredValue():
        return None
    if attr.GetNumTimeSamples() > 1:
        raise WarpwaterError(f"{_attr(where, name)} is time-sampled; it must be one constant value")
    value = np.asarray(python_attribute_value(attr), dtype=np.float64)
    if value.ndim != 0:
        raise WarpwaterError(f"{_attr(where, name)} must be a single number, got shape {value.shape}")
    return float(value)


def read_sources(stage, units) -> list[SourceSpec]:
    """Every prim carrying a ``warpwater:source_*`` attribute as a :class:`SourceSpec` (in
    metres), checked: Xformable, ``source_volume`` > 0 and ``source_radius`` > 0 both authored,
    ``source_foam`` and ``source_ramp`` >= 0, no unknown ``source_*`` name."""
    from pxr import UsdGeom

    prefix = f"{NAMESPACE}:source_"
    out = []
    for prim in stage.Traverse():
        names = [a.GetName() for a in prim.GetAttributes() if a.GetName().startswith(prefix)]
        if not names:
            continue
        where = f"USD prim {prim.GetPath()}"
        unknown = [n for n in names if n[len(NAMESPACE) + 1:] not in SOURCE_ATTRIBUTES]
        if unknown:
            short = unknown[0][len(NAMESPACE) + 1:]
            close = close_names(short, SOURCE_ATTRIBUTES)
            hint = f" (did you mean {NAMESPACE}:{close[0]}?)" if close else ""
            raise WarpwaterError(f"{where}: unknown attribute {unknown[0]}{hint}; a moving source takes "
                                 f"{', '.join(f'{NAMESPACE}:{s}' for s in SOURCE_ATTRIBUTES)}")
        if not prim.IsA(UsdGeom.Xformable):
            raise WarpwaterError(f"{where} carries {NAMESPACE}:source_volume but is a "
                                 f"{prim.GetTypeName() or 'typeless prim'}; a moving source must be Xformable")
        vals = {}
        for name in SOURCE_ATTRIBUTES:
            v = _source_value(prim, name, where)
            if v is not None:
                vals[name] = v * _scale(SOURCE_UNITS[name], units)
        for name in ("source_volume", "source_radius"):
            if name not in vals:
                raise WarpwaterError(f"{where}: a moving source needs {NAMESPACE}:{name}")
        volume = float(check_positive(_attr(where, "source_volume") + " [m^3]", vals["source_volume"]))
        radius = float(check_positive(_attr(where, "source_radius") + " [m]", vals["source_radius"]))
        foam = float(check_range(_attr(where, "source_foam") + " [1/s]", vals.get("source_foam", 0.0), 0.0))
        ramp = float(check_range(_attr(where, "source_ramp") + " [s]", vals.get("source_ramp", 0.0), 0.0))
        track = PrimTrack(stage, str(prim.GetPath()), units)
        for code in track.time_codes() or [0.0]:
            track(code / units.time_codes_per_second)  # every authored sample gives a finite position
        out.append(SourceSpec(str(prim.GetPath()), track, volume, radius, foam, ramp))
    return out
