"""A plan for a scene: the :class:`~warpwater.plan.SceneNeeds` of a loaded
:class:`warpwater.scene.Scene` (extent, camera, wind, bodies, water optics, foam) and
:func:`plan_scene` for a USD file (:mod:`warpwater.plan` chooses from the needs)."""

import math

import numpy as np

from .core import GRAVITY, WarpwaterError
from .plan import Plan, SceneNeeds, plan
from .plan_volume import camera_under_water, water_scatters


def _wind_from_model(model) -> float:
    """U [m/s] for a wave model: the spectrum's wind, else inverted from H_s = 4 sqrt(sum A^2 / 2)
    = 0.21 U^2 / g."""
    if model is None:
        return 0.0
    layers = getattr(model, "layers", None)
    if layers:
        return max(_wind_from_model(m) for m in layers)
    spec = getattr(model, "spectrum", None)
    if spec is not None and getattr(spec, "wind_speed", None):
        return float(spec.wind_speed)
    waves = getattr(model, "waves", None)
    if waves is not None:
        hs = 4.0 * math.sqrt(float(np.sum(np.asarray(waves.amplitude) ** 2)) / 2.0)
        return math.sqrt(hs * GRAVITY / 0.21)
    return 0.0


def scene_needs(scene, **overrides) -> SceneNeeds:
    """:class:`SceneNeeds` of a :class:`warpwater.scene.Scene`: extent from the water footprints,
    camera distance to the nearest water point and horizontal fov, wind from the wave models,
    bodies (which then must reflect: they move), scattering from the water bodies' optics, the
    camera under water when it is below a body's rest level (:mod:`warpwater.plan_volume`)."""
    boxes = [w.footprint() for w in scene.water if w.footprint() is not None]
    if not boxes:
        raise WarpwaterError("scene has no water prim with a footprint to plan for")
    x0, x1 = min(b[0] for b in boxes), max(b[1] for b in boxes)
    z0, z1 = min(b[2] for b in boxes), max(b[3] for b in boxes)
    extent = max(x1 - x0, z1 - z0)
    origin = max(math.hypot(x, z) for x in (x0, x1) for z in (z0, z1))
    kw = dict(extent=extent, origin_distance=origin, wind_speed=min(max(_wind_from_model(w.model)
                                                                         for w in scene.water), 60.0),
              bodies=len(scene.bodies), reflect_dynamic=bool(scene.bodies), water_scattering=water_scatters(scene),
              camera_under_water=camera_under_water(scene),
              foam=any(getattr(w, "foam_sim", None) is not None for w in scene.water))
    cam = scene.camera
    if cam is not None:
        px, py, pz = map(float, cam.position)
        nx, nz = min(max(px, x0), x1), min(max(pz, z0), z1)
        kw["camera_distance"] = max(math.sqrt((px - nx) ** 2 + py ** 2 + (pz - nz) ** 2), 0.1)
        kw["fov"] = math.degrees(2.0 * math.atan(float(cam.horizontal_aperture) / (2.0 * float(cam.focal_length))))
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return SceneNeeds(**kw)


def plan_scene(path, budget_ms=None, error=None, device=None, table=None, **overrides) -> Plan:
    """Plan for a USD scene (read with :func:`warpwater.load_scene`)."""
    from .scene import load_scene

    dev = None if device is None else ("gpu" if str(device).startswith(("cuda", "gpu")) else "cpu")
    needs = scene_needs(load_scene(path), budget_ms=budget_ms, error=error, device=dev, **overrides)
    return plan(needs, table)
