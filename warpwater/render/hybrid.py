"""Reflection techniques per frame, and the hybrid (SSR where it hits, probe / planar elsewhere).

:func:`render_reflections` runs one technique on a ray-traced frame and swaps the frame's
primary mirror reflection for the technique's (``composite_reflection``: out = color +
mask F (L_technique - L_raytraced), L_raytraced from ``traced_reflection``), so everything else
in the frame (refraction, sun lobe, absorption) is the ray tracer's and the error against the
ray-traced image is the technique's own. Pixels whose mirror ray meets the water again keep the
ray tracer's value (returned ``swapped`` mask = 0 there).

| technique | reflection at a water pixel |
| --- | --- |
| ``raytrace`` | the ray tracer's (unchanged frame) |
| ``ssr`` | SSR (Algorithm 1), sky cubemap on a miss |
| ``planar`` | planar reflection texture (mirror camera), sky outside it |
| ``cubemap`` | the probe (default: the static sky cubemap) along r, box-projected if the probe has a box |
| ``hybrid`` | w L_ssr + (1 - w) L_fallback, w the SSR confidence, fallback planar (default) or probe |
"""

import warp as wp

from ..core import WarpwaterError, check_choice
from .planar import PlanarReflection
from .probes import ReflectionProbe
from .reflection_passes import composite_reflection, probe_reflection, traced_reflection
from .ssr import SSRSettings, screen_space_reflections
from .ssr_march import STATUS_HIT

REFLECTION_TECHNIQUES = ("raytrace", "ssr", "planar", "cubemap", "hybrid")


def hybrid_reflections(buffers: dict, camera, fallback, settings: SSRSettings | None = None, device=None,
                       roughness: float = 0.0, out: dict | None = None) -> dict[str, wp.array]:
    """SSR blended by its confidence with ``fallback`` (a planar reflection buffer or a probe)."""
    return screen_space_reflections(buffers, camera, fallback=fallback, settings=settings, device=device,
                                    roughness=roughness, out=out)


class ReflectionPass:
    """Reusable per-frame reflection technique (caches the sky cubemap / probe and planar pass).

    Args:
        technique: one of :data:`REFLECTION_TECHNIQUES`.
        ssr: :class:`~warpwater.render.ssr.SSRSettings`.
        planar: :class:`~warpwater.render.planar.PlanarReflection` (default: half resolution at y = 0).
        probe: :class:`~warpwater.render.probes.ReflectionProbe` (default: the scene's sky cubemap).
        hybrid_fallback: "planar" or "probe".
        roughness: probe lookup roughness in [0, 1].
    """

    def __init__(self, technique: str = "ssr", ssr: SSRSettings | None = None, planar: PlanarReflection | None = None,
                 probe: ReflectionProbe | None = None, hybrid_fallback: str = "planar", roughness: float = 0.0,
                 probe_resolution: int = 64):
        self.technique = check_choice("reflections", technique, REFLECTION_TECHNIQUES)
        self.hybrid_fallback = check_choice("hybrid_fallback", hybrid_fallback, ("planar", "probe"))
        self.ssr = ssr if ssr is not None else SSRSettings()
        if not isinstance(self.ssr, SSRSettings):
            raise WarpwaterError(f"ssr must be SSRSettings, got {type(self.ssr).__name__}")
        self.planar = planar if planar is not None else PlanarReflection()
        self.probe = probe
        self.roughness = roughness
        self.probe_resolution = probe_resolution
        self._sky = None
        self._ssr_out = None  # arrays reused frame to frame (screen_space_reflections(out=...))

    def _probe(self, scene):
        if self.probe is not None:
            return self.probe
        if self._sky is None or self._sky[0] is not scene.environment:
            self._sky = (scene.environment,
                         ReflectionProbe.from_environment(scene.environment, resolution=self.probe_resolution, levels=1))
        return self._sky[1]

    def apply(self, renderer, scene, camera, buffers: dict, color) -> wp.array:
        """Frame-pass protocol of :class:`~warpwater.render.scene_adapter.SceneRenderer`: the
        technique's reflection composited onto ``color`` (a (H, W) vec3 array)."""
        return self(renderer, scene, camera, buffers, color)["color"]

    def __call__(self, renderer, scene, camera, buffers: dict | None = None, color=None) -> dict:
        """Apply to a frame ``renderer`` just rendered; returns ``color`` (composited onto ``color``,
        default the frame's), ``reflection``, ``traced`` (ray-traced reflection) and ``status``
        (int32, 1 = the technique's own reflection)."""
        b = buffers if buffers is not None else renderer.buffers
        dev = renderer.device
        base = b["color"] if color is None else color
        if self.technique == "raytrace":
            return {"color": base, "reflection": None, "traced": None, "status": None}
        shape = (camera.height, camera.width)
        single = wp.zeros(shape, dtype=wp.int32, device=dev)
        traced = traced_reflection(renderer, scene, camera, b, single)
        status = None
        if self.technique == "ssr":
            r = self._ssr_out = screen_space_reflections(b, camera, self._probe(scene), self.ssr, dev, self.roughness,
                                                         out=self._ssr_out)
            refl, status = r["reflection"], r["status"]
        elif self.technique == "planar":
            r = self.planar(renderer, scene, camera, b)
            refl, status = r["reflection"], r["status"]
        elif self.technique == "cubemap":
            refl = probe_reflection(b, camera, self._probe(scene), self.roughness, dev)
        else:
            if self.hybrid_fallback == "planar":
                fb = self.planar(renderer, scene, camera, b)["reflection"]
            else:
                fb = self._probe(scene)
            r = self._ssr_out = hybrid_reflections(b, camera, fb, self.ssr, dev, self.roughness, out=self._ssr_out)
            refl, status = r["reflection"], r["status"]
        # swap only where the ray tracer's primary reflection is the single-bounce one
        color = composite_reflection(base, single, b["water_fresnel"], refl, traced, dev)
        return {"color": color, "reflection": refl, "traced": traced, "status": status, "swapped": single}


def render_reflections(technique: str, renderer, scene, camera, **options) -> dict:
    """Render a frame with the ray tracer, then apply ``technique`` (:class:`ReflectionPass`)."""
    renderer.render(scene, camera)
    return ReflectionPass(technique, **options)(renderer, scene, camera)


__all__ = ["REFLECTION_TECHNIQUES", "ReflectionPass", "hybrid_reflections", "render_reflections", "STATUS_HIT"]
