"""Units of the ``warpwater:`` attributes, their conversion from a stage's units, and names
close to a misspelt one.

Every attribute a water prim, a body or the physics scene may carry has a dimension here:
``L`` a length (x metersPerUnit), ``V`` a speed (x metersPerUnit, per second), ``1/L`` an
inverse length (/ metersPerUnit), ``L^2`` an area rate such as a viscosity (x metersPerUnit^2), ``L^3`` a volume (x metersPerUnit^3), ``rho`` a density (x kilogramsPerUnit / metersPerUnit^3) or
``-`` none (counts, ratios, angles in degrees, times in seconds, tokens, files). Horizontal
pairs (x, z) and directions stay in warpwater's frame (the stage's frame turned Y-up); only
their lengths scale. On a stage in metres the values pass unchanged, and a name the table does
not know is left to the model (which refuses it, see :func:`attribute_hint`); on any other stage
an unknown name is refused, since its unit is unknown.
"""

from __future__ import annotations

import difflib

import numpy as np

from ..core import WarpwaterError
from .usd_conventions import NAMESPACE, SURFACE_ATTRIBUTES

L, V, INV_L, L2, L3, RHO, NONE = "L", "V", "1/L", "L^2", "L^3", "rho", "-"

SURFACE_UNITS = {"size": L, "resolution": NONE, "center": L}

MODEL_UNITS: dict[str, dict[str, str]] = {
    "flat": {"level": L, "current": V},
    "sines": {
        "wavelengths": L, "amplitudes": L, "directions": NONE, "speeds": V, "phases": NONE, "sharpness": NONE,
        "warp": L,
        # fBm form
        "octaves": NONE, "wavelength": L, "amplitude": L, "amplitude_gain": NONE, "frequency_gain": NONE,
        "direction": NONE, "spread": NONE, "seed": NONE, "speed_scale": NONE,
    },
    "gerstner": {
        "wavelengths": L, "amplitudes": L, "directions": NONE, "speeds": V, "phases": NONE, "steepness": NONE,
        "on_fold": NONE,
        # wind form
        "wind_speed": V, "direction": NONE, "spread": NONE, "count": NONE, "seed": NONE, "band": NONE,
    },
    "spectral": {
        "spectrum": NONE, "wind_speed": V, "direction": NONE, "fetch": L, "hs": L, "tp": NONE, "gamma": NONE,
        "depth": L, "spreading": NONE, "spread_s": NONE, "amplitude": NONE, "cutoff": L,
        "swell_hs": L, "swell_tp": NONE, "swell_direction": NONE, "swell_spread_s": NONE,
        "fft_resolution": NONE, "cascades": L, "choppiness": NONE, "seed": NONE, "loop_period": NONE,
        "foam_threshold": NONE, "foam_decay": NONE, "match_hs": NONE,
    },
    "flow": {
        "flow_center": L, "flow_size": L, "flow_map": NONE, "flow_max_speed": V, "flow_values": V,
        "centerline": L, "width": L, "speed": V, "profile_exponent": NONE, "direction": NONE,
        "obstacle_circles": L, "obstacle_polygon_points": L, "obstacle_polygon_counts": NONE,
        "flow_resolution": NONE, "cycle": NONE, "strength": NONE, "detail_amplitude": L,
        "detail_wavelength": L, "phase_noise": NONE, "noise_scale": L, "level": L,
    },
    "dynamic": {
        "foam_threshold": NONE, "foam_gain": NONE, "foam_half_life": NONE,  # a slope, 1/s, s: no length
        "grid_size": L, "grid_resolution": NONE, "grid_center": L, "depth": L, "dt": NONE, "damping": NONE,
        "viscosity": L2, "gravity": L, "border": NONE, "absorption": NONE, "start_time": NONE,
    },
}
"""Attribute name -> dimension, per wave model (``layered`` takes ``layers`` and each layer's
names under ``<layer>:``)."""

DYNAMIC_INPUT_UNITS = {"impulse_times": NONE, "impulse_points": L, "impulse_radii": L, "impulse_strengths": L,
                       "follow_offset": L, "coupling_strength": NONE, "coupling_spread": NONE,
                       "coupling_hull_foam": INV_L}
"""Water-prim attributes that feed a dynamic layer (``io/usd_sources.py``) rather than the model: on a
prim whose model is ``dynamic`` or ``layered`` with a ``dynamic`` layer."""

FOAM_UNITS = {"foamfield_size": L, "foamfield_resolution": NONE, "foamfield_crest_threshold": NONE,
              "foamfield_crest_rate": NONE, "foamfield_shore_rate": NONE, "foamfield_sea_half_life": NONE,
              "foamfield_wake_half_life": NONE, "foamfield_current": V, "foamfield_wave_velocity": NONE,
              "foamfield_bed": NONE, "foamfield_substeps": NONE,
              "spray_budget": NONE, "spray_rate": NONE, "spray_threshold": NONE, "spray_jet": V, "spray_spread": NONE,
              "spray_drag": NONE, "spray_wind": V, "spray_radius": L, "spray_foam_area": L2, "spray_lifetime": NONE,
              "spray_emit_size": L, "spray_emit_resolution": NONE, "spray_seed": NONE}
"""Water-prim attributes of the foam field and spray (issue 21, ``warpwater.scene_foam``), on any
model. ``foamfield_bed`` = (y_0 [m], slope_x, slope_z), a plane bed, and ``spray_rate``
[1/(m^2 s)] are read as authored (not converted: author them on a stage in metres)."""

SOURCE_UNITS = {"source_volume": L3, "source_radius": L, "source_foam": NONE, "source_ramp": NONE}
"""A moving source's attributes (any Xformable prim, ``io/usd_sources.py``)."""

BODY_UNITS = {"linear_drag": NONE, "quadratic_drag": INV_L, "angular_drag": NONE, "samples_per_axis": NONE,
              "sample_count": NONE}
SOLVER_UNITS = {"substeps": NONE, "max_substeps": NONE, "max_rate_dt": NONE, "water_density": RHO,
                "linear_drag": NONE, "quadratic_drag": INV_L, "angular_drag": NONE}


def water_attribute_names(model_name: str, attrs=()) -> list[str]:
    """Every ``warpwater:`` name (without the namespace) a water prim of ``model_name`` may carry
    (for ``layered``, the names of the layers listed in ``attrs["layers"]``)."""
    names = list(SURFACE_UNITS)
    if model_name == "layered":
        names.append("layers")
        for layer in _layers(attrs):
            names += [f"{layer}:{k}" for k in MODEL_UNITS.get(layer, {})]
    else:
        names += list(MODEL_UNITS.get(model_name, {}))
    if has_dynamic_layer(model_name, attrs):
        names += list(DYNAMIC_INPUT_UNITS)
    return names + list(FOAM_UNITS)


def has_dynamic_layer(model_name: str, attrs=()) -> bool:
    """True for model ``dynamic`` or ``layered`` listing a ``dynamic`` layer."""
    return model_name == "dynamic" or (model_name == "layered" and "dynamic" in _layers(attrs))


def _layers(attrs) -> list[str]:
    layers = dict(attrs).get("layers", ())
    return [str(x) for x in layers] if isinstance(layers, (list, tuple)) else []


def _dimension(model_name: str, key: str, attrs) -> str | None:
    if key in SURFACE_UNITS:
        return SURFACE_UNITS[key]
    if key in DYNAMIC_INPUT_UNITS and has_dynamic_layer(model_name, attrs):
        return DYNAMIC_INPUT_UNITS[key]
    if key in FOAM_UNITS:
        return FOAM_UNITS[key]
    if model_name == "layered":
        if key == "layers":
            return NONE
        layer, _, sub = key.partition(":")
        return MODEL_UNITS.get(layer, {}).get(sub) if layer in _layers(attrs) else None
    return MODEL_UNITS.get(model_name, {}).get(key)


def _scale(dimension: str, units) -> float:
    m, kg = units.meters_per_unit, units.kilograms_per_unit
    return {L: m, V: m, INV_L: 1.0 / m, L2: m * m, L3: m**3, RHO: kg / m**3, NONE: 1.0}[dimension]


def _scaled(value, factor: float):
    if factor == 1.0 or isinstance(value, (str, bool, np.bool_)):
        return value
    if isinstance(value, np.ndarray):
        return value.astype(np.float64) * factor
    if isinstance(value, (list, tuple)):
        return tuple(float(v) * factor for v in value)
    return float(value) * factor


def close_names(name: str, allowed) -> list[str]:
    """Up to two allowed names closest to ``name`` (difflib ratio >= 0.7)."""
    return difflib.get_close_matches(name, list(allowed), n=2, cutoff=0.7)


def unknown_name_message(names, allowed) -> str:
    """"unknown attribute warpwater:x (did you mean warpwater:y?), ...; accepted: ..."."""
    parts = []
    for name in names:
        close = close_names(name, allowed)
        hint = f" (did you mean {' or '.join(f'{NAMESPACE}:{c}' for c in close)}?)" if close else ""
        parts.append(f"{NAMESPACE}:{name}{hint}")
    what = "attribute" if len(parts) == 1 else "attributes"
    return f"unknown {what} {', '.join(parts)}; accepted: {', '.join(f'{NAMESPACE}:{a}' for a in allowed)}"


def convert_water_attributes(model_name: str, attrs: dict, units, where: str) -> dict:
    """A water prim's attributes in warpwater units (metres): each value times its dimension's
    factor. On a non-metre stage an attribute without a known dimension is refused."""
    if units.meters_per_unit == 1.0:
        return dict(attrs)
    out = {}
    unknown = []
    for key, value in attrs.items():
        dim = _dimension(model_name, key, attrs)
        if dim is None:
            unknown.append(key)
            continue
        out[key] = _scaled(value, _scale(dim, units))
    if unknown:
        raise WarpwaterError(
            f"{where}: cannot convert from metersPerUnit = {units.meters_per_unit:g}: "
            f"{unknown_name_message(unknown, water_attribute_names(model_name, attrs))}")
    return out


def convert_attributes(attrs: dict, table: dict, units) -> dict:
    """Body or physics-scene attributes (names already checked against ``table``) in warpwater units."""
    return {k: _scaled(v, _scale(table[k], units)) for k, v in attrs.items()}


def unknown_water_attributes(model_name: str, attrs) -> tuple[list[str], list[str]]:
    """(names the table does not know for ``model_name``, the accepted model names); both empty
    for a model the table does not describe."""
    if model_name != "layered" and model_name not in MODEL_UNITS:
        return [], []
    allowed = [a for a in water_attribute_names(model_name, attrs) if a not in SURFACE_ATTRIBUTES]
    return [k for k in attrs if k not in allowed and k not in SURFACE_ATTRIBUTES], allowed


def likely_typos(model_name: str, attrs) -> list[str]:
    """Unknown names with a close accepted name (see :func:`close_names`)."""
    unknown, allowed = unknown_water_attributes(model_name, attrs)
    return [k for k in unknown if close_names(k, allowed)]


def attribute_hint(model_name: str, attrs, model_message: str = "") -> str:
    """For a model that refused its attributes: the names it does not know, each with the closest
    accepted names, and the accepted list ("" when every name is known). If ``model_message``
    already names the unknown attributes and lists the allowed ones, only the suggestions."""
    unknown, allowed = unknown_water_attributes(model_name, attrs)
    if not unknown:
        return ""
    if "unknown attribute" not in model_message:
        return unknown_name_message(unknown, allowed)
    hints = [f"{NAMESPACE}:{k}: did you mean {' or '.join(f'{NAMESPACE}:{c}' for c in close_names(k, allowed))}?"
             for k in unknown if close_names(k, allowed)]
    return "; ".join(hints)
