"""Water optics: the inherent optical properties a water prim may author, their presets, and
how the layers that set them (a preset, explicit values, the command line) combine.

A water prim (any ``warpwater:model``, ``"static"`` included) may carry

* ``warpwater:optics`` (token): a preset name, one of :data:`PRESETS`;
* ``warpwater:ior`` (double): refractive index, in (1, 3];
* ``warpwater:absorption`` (color3f / float3 / double3): sigma_a per RGB channel [1/stage unit];
* ``warpwater:scattering`` (color3f / float3 / double3): sigma_s per RGB channel [1/stage unit];
* ``warpwater:phase_g`` (double): Henyey-Greenstein anisotropy g, in (-1, 1).

Coefficients are inverse lengths: the reader divides them by ``metersPerUnit`` (a stage in cm
authoring 0.0022 1/cm gives 0.22 1/m). Precedence, per property, lowest first: the renderer's
default (pure water) < the bound UsdPreviewSurface (``ior`` only) < ``warpwater:optics`` <
``warpwater:<property>`` < ``warpwater render --water-optics`` < ``--absorption`` /
``--scattering``. So a ``warpwater:ior`` overrides UsdPreviewSurface's ``inputs:ior``;
UsdPreviewSurface ``opacity`` is never used (transparency follows from the coefficients).

This module is data and checks only (numpy; ``pxr`` is imported inside :func:`optics_from_prim`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..core import WATER_IOR, WarpwaterError, check_finite, check_range

OPTICS_ATTRIBUTES = ("optics", "ior", "absorption", "scattering", "phase_g")
"""``warpwater:`` names of the optics (without the namespace); none is a wave-model parameter."""

INVERSE_LENGTH_ATTRIBUTES = ("absorption", "scattering")
"""Optics attributes in 1/length (divided by ``metersPerUnit`` on read)."""

PURE_WATER_ABSORPTION = (0.22, 0.057, 0.010)
"""sigma_a of pure water [1/m] at 600 / 550 / 460 nm (the R, G, B channels): Pope & Fry 1997,
"Absorption spectrum (380-700 nm) of pure water", Applied Optics, to two significant digits.
It is the renderer's default absorption."""

PRESETS: dict[str, dict] = {
    "clear": dict(absorption=(0.0, 0.0, 0.0), scattering=(0.0, 0.0, 0.0), phase_g=0.0,
                  source="no medium: transmittance 1, no in-scatter (the surface's refraction alone)"),
    # Pure water's molecular scattering (of order 1e-3 1/m in the visible, Morel 1974) is left
    # out: with scattering None the in-scatter is the deep-water body colour (UsdPreviewSurface
    # diffuseColor, else the renderer's default), so this preset is exactly the renderer's default.
    "pure_water": dict(absorption=PURE_WATER_ABSORPTION, scattering=None, phase_g=0.0,
                       source="absorption: Pope & Fry 1997 at 600/550/460 nm; scattering neglected"),
}
"""Named optics. ``scattering`` None: no scattering coefficient; the in-scatter is the
deep-water body colour. Jerlov ocean types and a muddy river are not included: their a and b
at 600/550/460 nm are not reproduced here from a source at hand (see docs/usd-schema.md)."""

DEFAULT_PRESET = "pure_water"


@dataclass
class WaterOptics:
    """One layer of water optics; a None field is not set by this layer.

    Attributes:
        preset: a :data:`PRESETS` name; it sets absorption, scattering and phase_g below the
            explicit fields of the same layer.
        ior: refractive index, (1, 3].
        absorption: sigma_a per RGB channel [1/m], each >= 0.
        scattering: sigma_s per RGB channel [1/m], each >= 0.
        phase_g: Henyey-Greenstein anisotropy g in (-1, 1) (0 isotropic, > 0 forward).
    """

    preset: str | None = None
    ior: float | None = None
    absorption: tuple | None = None
    scattering: tuple | None = None
    phase_g: float | None = None

    def __post_init__(self):
        check_optics(self)

    def is_empty(self) -> bool:
        return all(getattr(self, f.name) is None for f in fields(self))


def _coefficients(name: str, value) -> tuple:
    arr = check_finite(name, value)
    if arr.shape != (3,):
        raise WarpwaterError(f"{name} must be 3 numbers (R, G, B) [1/m], got {value!r}")
    check_range(f"{name} [1/m]", arr, 0.0)
    return tuple(float(v) for v in arr)


def check_optics(optics: WaterOptics, names: dict | None = None) -> WaterOptics:
    """Validate (and normalise) every set field; ``names`` maps a field to the name an error
    gives it (an attribute path or a command-line flag). Raises WarpwaterError."""
    names = {f.name: f.name for f in fields(WaterOptics)} | dict(names or {})
    if optics.preset is not None:
        if not isinstance(optics.preset, str) or optics.preset not in PRESETS:
            raise WarpwaterError(f"{names['preset']} must be one of {', '.join(PRESETS)}, got {optics.preset!r}")
    if optics.ior is not None:
        optics.ior = float(check_range(names["ior"], optics.ior, 1.0, 3.0, lo_open=True))
    for key in INVERSE_LENGTH_ATTRIBUTES:
        value = getattr(optics, key)
        if value is not None:
            setattr(optics, key, _coefficients(names[key], value))
    if optics.phase_g is not None:
        optics.phase_g = float(check_range(names["phase_g"], optics.phase_g, -1.0, 1.0, lo_open=True, hi_open=True))
    return optics


@dataclass
class ResolvedOptics:
    """The optics a render uses, and which properties fell back to a default.

    ``ior`` None: from the UsdPreviewSurface if one is bound, else :data:`~warpwater.core.WATER_IOR`
    (the renderer fills it). ``scattering`` None: the in-scatter is the deep-water body colour.
    """

    ior: float | None
    absorption: tuple
    scattering: tuple | None
    phase_g: float
    defaults: list
    """Names of the properties no layer set: subset of ("ior", "absorption", "scattering", "phase_g")."""


def resolve_optics(*layers: WaterOptics | None) -> ResolvedOptics:
    """Combine layers, lowest precedence first: each layer's preset, then its explicit fields,
    replaces what the layers below set (see the module docstring)."""
    value = {"ior": None, "absorption": None, "scattering": None, "phase_g": None}
    set_by = set()
    for layer in layers:
        if layer is None:
            continue
        if layer.preset is not None:
            p = PRESETS[layer.preset]
            value.update(absorption=p["absorption"], scattering=p["scattering"], phase_g=p["phase_g"])
            set_by |= {"absorption", "scattering", "phase_g"}
        for key in value:
            v = getattr(layer, key)
            if v is not None:
                value[key] = v
                set_by.add(key)
    default = PRESETS[DEFAULT_PRESET]
    defaults = [k for k in value if k not in set_by]
    return ResolvedOptics(ior=value["ior"],
                          absorption=value["absorption"] if "absorption" in set_by else default["absorption"],
                          scattering=value["scattering"] if "scattering" in set_by else default["scattering"],
                          phase_g=value["phase_g"] if "phase_g" in set_by else default["phase_g"],
                          defaults=defaults)


def optics_attributes(optics: WaterOptics | None) -> dict:
    """``warpwater:`` attributes (name without namespace -> value in metres) of the set fields."""
    if optics is None:
        return {}
    out = {}
    for key in OPTICS_ATTRIBUTES:
        v = getattr(optics, "preset" if key == "optics" else key)
        if v is not None:
            out[key] = v
    return out


_VEC3_TYPES = ("color3f", "color3d", "float3", "double3", "vector3f", "vector3d")
_SCALAR_TYPES = ("double", "float")


def optics_from_prim(prim, meters_per_unit: float) -> WaterOptics | None:
    """The authored ``warpwater:`` optics of a prim in warpwater units (coefficients / metersPerUnit),
    or None if it authors none. Wrong types, negative / NaN coefficients, g outside (-1, 1), an
    ior outside (1, 3] or an unknown preset raise WarpwaterError naming the attribute."""
    from pxr import Usd

    kwargs, names = {}, {}
    for key in OPTICS_ATTRIBUTES:
        attr = prim.GetAttribute(f"warpwater:{key}")
        if not attr or not attr.HasAuthoredValue():
            continue
        field_name = "preset" if key == "optics" else key
        where = f"USD attribute {attr.GetPath()}"
        type_name = str(attr.GetTypeName())
        allowed = ("token", "string") if key == "optics" else \
            _VEC3_TYPES if key in INVERSE_LENGTH_ATTRIBUTES else _SCALAR_TYPES
        if type_name not in allowed:
            raise WarpwaterError(f"{where} has type {type_name!r}; it must be one of {', '.join(allowed)}")
        value = attr.Get(Usd.TimeCode.Default())
        if value is None:
            value = attr.Get(Usd.TimeCode.EarliestTime())
        if value is None:
            raise WarpwaterError(f"{where} has no value (neither a default nor a time sample)")
        if key == "optics":
            value = str(value)
        elif key in INVERSE_LENGTH_ATTRIBUTES:
            value = tuple(float(c) for c in value)
        else:
            value = float(value)
        kwargs[field_name], names[field_name] = value, where
    if not kwargs:
        return None
    optics = WaterOptics.__new__(WaterOptics)
    for f in fields(WaterOptics):
        setattr(optics, f.name, kwargs.get(f.name))
    check_optics(optics, names)  # in the stage's units: a negative or NaN value is wrong in any unit
    for key in INVERSE_LENGTH_ATTRIBUTES:
        v = getattr(optics, key)
        if v is not None and meters_per_unit != 1.0:
            setattr(optics, key, tuple(c / meters_per_unit for c in v))
    return optics


__all__ = ["DEFAULT_PRESET", "OPTICS_ATTRIBUTES", "PRESETS", "PURE_WATER_ABSORPTION", "ResolvedOptics",
           "WATER_IOR", "WaterOptics", "check_optics", "optics_attributes", "optics_from_prim", "resolve_optics"]
