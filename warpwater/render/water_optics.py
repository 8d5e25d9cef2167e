"""Water optics in the ray tracer without volumetric marching: what the extinction and the
deep-water in-scatter of a scene are, given its authored optics
(:mod:`warpwater.io.water_optics`), its UsdPreviewSurface and its light.

Every underwater segment of length d (seen through the surface, or with the camera under
water) carries, per RGB channel,

    L = T L_behind + (1 - T) L_s,   T = exp(-(sigma_a + sigma_s) d)

(:func:`~warpwater.render.wavefront.trace_ray`), so a pixel is never brighter than what lies
behind the water plus L_s. With a scattering coefficient, L_s is the single-scattering radiance
of an infinitely deep homogeneous column in a two-stream (vertical paths) approximation: the
downwelling irradiance E_d just below the surface decays as exp(-sigma_t z), a fraction B(g) of
what scatters goes back up and decays as exp(-sigma_t z) again, so the upwelling irradiance is
E_u = integral_0^inf B sigma_s E_d exp(-2 sigma_t z) dz = omega B E_d / 2, taken as Lambertian:

    L_s = omega B(g) E_d / (2 pi),   omega = sigma_s / (sigma_a + sigma_s)  (0 where both are 0)

with B(g) = (1 - g) / (2 g) ((1 + g) / sqrt(1 + g^2) - 1) the backward-hemisphere fraction of
the Henyey-Greenstein phase function (1/2 at g = 0). Since omega <= 1 and B <= 1, L_s <= E_d /
(2 pi): the column returns at most half the light that reaches it. Without a scattering
coefficient (the default, pure water) L_s is today's deep-water body colour: rho E_d / pi with
rho the UsdPreviewSurface ``diffuseColor``, else :class:`~warpwater.render.scene_data.RenderWater`'s
default ``scatter_color``; so the default image is unchanged. E_d = (1 - F(mu_sun)) E_sun mu_sun
+ E_sky(up) (F: exact Fresnel into the water, mu_sun: the sun's elevation sine).
"""

from __future__ import annotations

import math

import numpy as np

from ..core import WATER_IOR
from ..io.water_optics import PRESETS, PURE_WATER_ABSORPTION, WaterOptics, resolve_optics
from .scene_data import DEFAULT_SCATTER_COLOR

RENDER_DEFAULT_SCATTER = DEFAULT_SCATTER_COLOR
"""In-scatter radiance of the renderer's default water (RenderWater.scatter_color's default)."""


def fresnel_into_water(cos_i: float, ior: float) -> float:
    """Exact unpolarised Fresnel reflectance from air into a medium of index ``ior`` (host, scalar)."""
    c = min(max(cos_i, 0.0), 1.0)
    cos_t = math.sqrt(1.0 - (1.0 - c * c) / (ior * ior))
    rs = (c - ior * cos_t) / (c + ior * cos_t)
    rp = (ior * c - cos_t) / (ior * c + cos_t)
    return 0.5 * (rs * rs + rp * rp)


def downwelling_irradiance(env, sun, ior: float) -> np.ndarray:
    """E_d just below a flat surface (RGB, float64): refracted sun plus the sky on an upward normal."""
    up = env.irradiance(np.array([[0.0, 1.0, 0.0]])).numpy()[0].astype(np.float64)
    ly = max(sun.direction[1], 0.0)
    e_sun = np.asarray(sun.irradiance) * ly * (1.0 - fresnel_into_water(ly, ior))
    return e_sun + up


def hg_backscatter_fraction(g: float) -> float:
    """B(g) = (1 - g) / (2 g) ((1 + g) / sqrt(1 + g^2) - 1): the share of Henyey-Greenstein
    scattering into the backward hemisphere (1/2 at g = 0, -> 0 as g -> 1, -> 1 as g -> -1)."""
    g = float(g)
    r = math.sqrt(1.0 + g * g)
    # the same, with (1 + g) / r - 1 = 2 g / (r (1 + g + r)): no cancellation near g = 0
    return (1.0 - g) / (r * (1.0 + g + r))


def deep_inscatter(absorption, scattering, g: float, e_down) -> np.ndarray:
    """L_s = omega B(g) E_d / (2 pi) per channel (module docstring), float64."""
    a = np.asarray(absorption, np.float64)
    s = np.asarray(scattering, np.float64)
    t = a + s
    omega = np.divide(s, t, out=np.zeros(3), where=t > 0.0)
    return omega * hg_backscatter_fraction(g) * np.asarray(e_down, np.float64) / (2.0 * math.pi)


def _fmt(v) -> str:
    return "(" + ", ".join(f"{c:g}" for c in v) + ")"


def water_render_optics(optics: WaterOptics | None, material, env, sun,
                        override: WaterOptics | None = None) -> tuple[dict, str | None]:
    """(RenderWater keyword arguments, a note naming the defaults used or None).

    ``optics``: the water prim's authored optics; ``material``: its
    :class:`~warpwater.io.WaterMaterial` or None; ``override``: the command line's (above the
    stage, see :mod:`warpwater.io.water_optics`). The ``ior`` is ``warpwater:ior`` over the
    UsdPreviewSurface ``ior`` over 1.333; the roughness is the UsdPreviewSurface's.
    """
    res = resolve_optics(optics, override)
    defaults = []
    if res.ior is not None:
        ior = res.ior
    elif material is not None:
        ior = float(material.ior)
    else:
        ior = WATER_IOR
        defaults.append(f"ior {WATER_IOR:g}")
    kwargs = dict(ior=ior, absorption=tuple(res.absorption), phase_g=float(res.phase_g))
    if material is not None:
        kwargs["roughness"] = float(material.roughness)
    if "absorption" in res.defaults:
        defaults.append(f"absorption {_fmt(PURE_WATER_ABSORPTION)} 1/m (pure water, Pope & Fry 1997)")
    if res.scattering is None:
        kwargs["scattering"] = (0.0, 0.0, 0.0)
        if material is not None:
            # today's body colour: L_s = rho E_d / pi (the default image must not change)
            e_down = downwelling_irradiance(env, sun, ior)
            kwargs["scatter_color"] = tuple(np.asarray(material.color, np.float64) * e_down / math.pi)
            what = "the UsdPreviewSurface diffuseColor's deep-water colour"
        else:
            what = f"the renderer's deep-water colour {_fmt(RENDER_DEFAULT_SCATTER)}"
        if "scattering" in res.defaults:
            defaults.append(f"no scattering coefficient (in-scatter: {what})")
    else:
        kwargs["scattering"] = tuple(res.scattering)
        kwargs["scatter_color"] = tuple(deep_inscatter(res.absorption, res.scattering, res.phase_g,
                                                       downwelling_irradiance(env, sun, ior)))
    if "phase_g" in res.defaults and res.scattering is not None:
        defaults.append("phase_g 0 (isotropic)")
    if not defaults:
        return kwargs, None
    return kwargs, ("water optics: using the default " + "; ".join(defaults) +
                    f" (set warpwater:optics ({', '.join(PRESETS)}), warpwater:absorption, warpwater:scattering, "
                    "warpwater:phase_g, warpwater:ior, or --water-optics / --absorption / --scattering)")
