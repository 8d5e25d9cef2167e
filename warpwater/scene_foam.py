"""The foam field and spray of a scene's water (issue 21): USD attributes on the water prim, and the
per-frame driver :func:`warpwater.scene.simulate` calls (docs/foam.md, docs/usd-schema.md
"Foam field and spray").

A water prim with any ``warpwater:foamfield_*`` attribute gets a :class:`~warpwater.foam.FoamField`
(centred on its grid, as wide as its widest side unless ``foamfield_size``), any ``warpwater:spray_*``
attribute a :class:`~warpwater.foam.SprayParticles` ring (fed into the foam field on re-entry when
there is one). Where the water has a ``warpwater:follow`` target (a dynamic layer's), the foam grid
and the spray's emitter grid are centred on it (+ ``follow_offset``) every frame, in whole cells. Each frame f > 0 at time t, after the surface's ``update(t)``:

    foam.step(dt / k, model, t)  k times (k = ``foamfield_substeps``, dt = 1 / fps);  spray.step(dt, model, t)

(before them, the floating bodies on that water put down wake foam and throw slam spray,
``warpwater.foam.bodies``, and a dynamic layer's steep waves wake foam by its own foam law,
``FoamField.inject_slope`` with its foam_threshold and foam_gain, or 0.2 and 5 /s); then the written ``primvars:foam`` is c = 1 - (1 - c_model)(1 - c_field) at the vertices' world rest
points (c_model: the model's own foam where it has one, e.g. the spectral ocean's Jacobian foam), and
the spray's alive particles go to the sibling ``UsdGeom.Points`` prim ``<water>_Spray``
(``io/usd_spray.py``). A NaN in the foam velocity raises; a clamped Courant number is warned about
once per water prim (raise ``foamfield_substeps``).
"""

import dataclasses
import re
import warnings

import numpy as np

from .core import WarpwaterError, check_finite, check_int

FOAM_FIELDS = ("size", "resolution", "crest_threshold", "crest_rate", "shore_rate", "sea_half_life", "wake_half_life",
               "current", "wave_velocity")
SPRAY_FIELDS = ("budget", "rate", "threshold", "jet", "spread", "drag", "wind", "foam_area", "lifetime", "emit_size",
                "emit_resolution", "seed")
CURRENT_MODELS = ("flat", "flow", "dynamic")
"""Models whose horizontal velocity is a current (``wave_velocity`` defaults to 1 on them, else 0)."""


@dataclasses.dataclass
class FoamSpec:
    """What a water prim's ``foamfield_*`` / ``spray_*`` attributes ask for (values as authored)."""

    foam: dict | None
    spray: dict | None
    bed: tuple | None = None
    substeps: int = 1

    def to_attributes(self) -> dict:
        out = {}
        if self.foam is not None:
            out.update({f"foamfield_{k}": v for k, v in self.foam.items()})
            if self.bed is not None:
                out["foamfield_bed"] = tuple(self.bed)
            out["foamfield_substeps"] = int(self.substeps)
        if self.spray is not None:
            spray = dict(self.spray)
            if "radius_min" in spray:
                spray["radius"] = (spray.pop("radius_min"), spray.pop("radius_max"))
            out.update({f"spray_{k}": v for k, v in spray.items()})
        return out


def _plain(value):
    if isinstance(value, np.ndarray):
        return tuple(float(v) for v in value.ravel()) if value.ndim else value.item()
    if isinstance(value, (list, tuple)):
        return tuple(float(v) for v in value)
    if hasattr(value, "__len__") and not isinstance(value, str):  # a Gf vector
        return tuple(float(v) for v in value)
    return value


def pop_foam_attributes(attrs: dict, where: str) -> FoamSpec | None:
    """Take the ``foamfield_*`` and ``spray_*`` names out of ``attrs`` (a water prim's attributes,
    without the namespace) and check them (one error naming the attribute); None when there are none."""
    from .foam import FoamSettings, SpraySettings

    foam = {k[10:]: _plain(attrs.pop(k)) for k in list(attrs) if k.startswith("foamfield_")
            and k[10:] in FOAM_FIELDS + ("bed", "substeps")}
    spray = {k[6:]: _plain(attrs.pop(k)) for k in list(attrs) if k.startswith("spray_")
             and k[6:] in SPRAY_FIELDS + ("radius",)}
    if not foam and not spray:
        return None
    bed = foam.pop("bed", None)
    substeps = foam.pop("substeps", 1)
    try:
        substeps = check_int("warpwater:foamfield_substeps", substeps, 1, 64)
        if bed is not None:
            b = check_finite("warpwater:foamfield_bed", bed)
            if b.shape != (3,):
                raise WarpwaterError(f"warpwater:foamfield_bed must be (y_0, slope_x, slope_z), got shape {b.shape}")
            bed = tuple(map(float, b))
        FoamSettings(**foam)
        if "radius" in spray:
            r = check_finite("warpwater:spray_radius", spray.pop("radius"))
            if r.shape != (2,):
                raise WarpwaterError(f"warpwater:spray_radius must be (r_min, r_max) [m], got shape {r.shape}")
            spray["radius_min"], spray["radius_max"] = float(r[0]), float(r[1])
        SpraySettings(**spray)
    except (WarpwaterError, TypeError) as exc:
        msg = re.sub(r"\b(foam|spray) (\w+)", lambda m: f"warpwater:{'foamfield' if m[1] == 'foam' else 'spray'}_{m[2]}",
                     str(exc))
        raise WarpwaterError(f"{where}: {msg}") from None
    return FoamSpec(foam=foam if (foam or bed is not None or not spray) else {}, spray=spray or None, bed=bed,
                    substeps=substeps)


@dataclasses.dataclass
class _Item:
    body: object
    field: object
    spray: object
    substeps: int
    rest_xz: object = None
    writer: object = None
    warned: bool = False
    bodies: list = dataclasses.field(default_factory=list)
    layer: object = None
    follow: object = None
    offset: object = None
    bed: object = None


def _bed_function(plane, body, meshes, device):
    """field -> y_bed (relative to the still water) per cell of a water body's foam grid, whose
    cells are world (x, z) (``FoamField.set_bed``): the authored
    plane ``warpwater:foamfield_bed`` (y_0, slope_x, slope_z) where there is one, else the scenery
    under the water (``foam/bed.py``: rays from the still-water plane, on the device), else None
    (deep water)."""
    if plane is not None:
        y0, sx, sz = plane
        return lambda field: (lambda c: y0 + sx * c[..., 0] + sz * c[..., 1])(field.cell_centers())
    if not meshes:
        return None
    from .foam.bed import SceneryBed

    m = np.eye(4) if body.local_to_world is None else np.asarray(body.local_to_world, np.float64)
    level = float(m[3, 1])  # the still water's world height; the grid's cells are world (x, z)
    local = []
    for mesh in meshes:
        lw = np.asarray(mesh.local_to_world, np.float64)
        w = np.asarray(mesh.points, np.float64) @ lw[:3, :3] + lw[3, :3]
        local.append((w - [0.0, level, 0.0], np.asarray(mesh.face_indices).reshape(-1)))
    bed = SceneryBed(local, device)  # one BVH; a moving grid only re-casts its rays
    if bed.empty:
        return None
    return lambda field: bed.cells(field.origin, field.cell, field.settings.resolution,
                                   field.bed if field._has_bed else None)


class FoamDriver:
    """The foam fields and spray of a scene's water bodies during :func:`simulate` (module docstring)."""

    def __init__(self, scene, fps: float, device, stage, write=("points", "normals", "foam"), groups=()):
        from .foam import FoamField, FoamSettings, SprayParticles, SpraySettings
        from .io.usd_spray import SPRAY_SUFFIX, SprayPointsWriter

        self.dt = 1.0 / float(fps)
        self.write_foam = "foam" in write
        self.items = {}
        for body in scene.water:
            spec = getattr(body, "foam_sim", None)
            if spec is None or body.model is None:
                continue
            field = None
            x0, x1, z0, z1 = body.footprint()  # world (x, z): where the surface samples its model and foam
            center = (0.5 * (x0 + x1), 0.5 * (z0 + z1))
            size = float(max(x1 - x0, z1 - z0))
            if spec.foam is not None:
                kw = {"size": size, "resolution": 256,
                      "wave_velocity": 1.0 if body.model.model_name in CURRENT_MODELS else 0.0, **spec.foam}
                field = FoamField(FoamSettings(**kw), center=center, device=device)
                bed_fn = _bed_function(spec.bed, body, scene.meshes, device)
                if bed_fn is not None:
                    field.set_bed(bed_fn(field))
            spray = None
            if spec.spray is not None:
                kw = {"emit_size": field.settings.size if field else size,
                      "emit_resolution": min(256, field.settings.resolution) if field else 256, **spec.spray}
                spray = SprayParticles(SpraySettings(**kw), center=center, foam=field, device=device)
            item = _Item(body, field, spray, spec.substeps)
            item.bed = bed_fn if field is not None else None
            from .foam.bodies import BodyFoam

            index = next(k for k, w in enumerate(scene.water) if w is body)
            from .scene_dynamic import dynamic_layer

            item.layer = dynamic_layer(body.model)[0]
            inputs = getattr(body, "inputs", None)
            if inputs is not None and inputs.follow is not None:  # the water's follow target: the grid follows too
                item.follow, item.offset = inputs.follow, np.asarray(inputs.follow_offset, np.float64)
            item.bodies = [BodyFoam(g, [scene.bodies[i] for i in g.indices], device) for g in groups
                           if g.water_index == index and g.water is not None]
            if spray is not None:
                item.writer = SprayPointsWriter(stage, body.prim_path + SPRAY_SUFFIX)
            self.items[body.prim_path] = item

    def frame(self, body, surf, f: int, t: float, primvars):
        """Step body's foam and spray to frame ``f`` at time ``t`` (none at f = 0), write the spray
        frame, and return ``primvars`` with "foam" the combined coverage (module docstring)."""
        item = self.items.get(body.prim_path)
        if item is None:
            return primvars
        model = body.model
        if item.follow is not None:  # centred on the follow target (whole cells), like a dynamic layer's grid
            p = item.follow(t) + item.offset
            if item.field is not None:
                origin = item.field.origin
                item.field.recenter(p)
                if item.bed is not None and item.field.origin != origin:  # the bed of the cells now under the grid
                    item.field.set_bed(item.bed(item.field))
            if item.spray is not None:
                item.spray.recenter(p)
        if f > 0:
            for bf in item.bodies:  # wake foam and slam spray of the bodies on this water (foam/bodies.py)
                bf.step(bf.group.water, t, self.dt, item.field, item.spray)
            if item.field is not None and item.layer is not None:  # a dynamic layer's steep waves: wake foam
                lf = item.layer.foam
                item.field.inject_slope(item.layer, t, self.dt, *((lf.threshold, lf.gain) if lf else (0.2, 5.0)))
            if item.field is not None:
                for _ in range(item.substeps):
                    item.field.step(self.dt / item.substeps, model, t)
                if item.field.check_cfl() and not item.warned:
                    item.warned = True
                    warnings.warn(f"water prim {body.prim_path}: the foam moves more than a cell a step somewhere "
                                  f"(Courant number clamped at 1); raise warpwater:foamfield_substeps", stacklevel=3)
            if item.spray is not None:
                item.spray.step(self.dt, model, t)
        if item.spray is not None:
            item.writer.write_frame(float(f), **item.spray.snapshot())
        if item.field is None or not self.write_foam:
            return primvars
        import warp as wp

        from .surface.surface import world_rest_xz
        from .waves.layered_foam import combine_coverage

        if item.rest_xz is None:
            item.rest_xz = wp.empty(surf.rest.shape[0], dtype=wp.vec2, device=surf.device)
            wp.launch(world_rest_xz, surf.rest.shape[0], inputs=[surf.rest, surf.local_to_world],
                      outputs=[item.rest_xz], device=surf.device)
        cov = item.field.sample(item.rest_xz)
        if surf.foam is not None:
            wp.launch(combine_coverage, cov.shape[0], inputs=[cov, surf.foam], device=surf.device)
        out = dict(primvars or {})
        out["foam"] = cov.numpy()
        return out


def define_spray_prims(scene, stage) -> None:
    """Define the ``<water>_Spray`` Points prim of each water body with spray on ``stage`` (the static
    layer of a parallel simulate, whose value clips then carry the frames: scene_parallel)."""
    from .io.usd_spray import SPRAY_SUFFIX, SprayPointsWriter

    for body in scene.water:
        spec = getattr(body, "foam_sim", None)
        if spec is not None and spec.spray is not None and body.model is not None:
            SprayPointsWriter(stage, body.prim_path + SPRAY_SUFFIX)


SPRAY_PARTICLE_BYTES = 24
"""Stage bytes of one written particle a frame: a point (12), a width (4) and an id (8)."""


def spray_frame_bytes(scene) -> int:
    """The most stage bytes a frame of the scene's spray can take (every slot of every budget alive),
    for ``simulate``'s memory check."""
    from .foam import SpraySettings

    total = 0
    for body in scene.water:
        spec = getattr(body, "foam_sim", None)
        if spec is not None and spec.spray is not None:
            total += SPRAY_PARTICLE_BYTES * int(spec.spray.get("budget", SpraySettings.budget))
    return total
