"""Distant lighting: the sun, a procedural daylight sky baked to a cubemap, lat-long maps.

Every renderer pass reads distant light through one ``@wp.func``,
:func:`environment_lookup` ``(env, direction) -> radiance``, and diffuse ambient through
:func:`environment_irradiance` ``(env, normal) -> irradiance`` (order-2 spherical harmonics).

**Sky model** (:func:`daylight_sky_radiance`): the luminance distribution of the CIE standard
clear sky (CIE S 011/E:2003, type 12, Perez form)

    L(theta, gamma) / L_z = f(gamma) phi(theta) / (f(theta_s) phi(0)),
    phi(theta) = 1 + a exp(b / cos theta),
    f(gamma)   = 1 + c (exp(d gamma) - exp(d pi / 2)) + e cos^2 gamma,
    (a, b, c, d, e) = (-1, -0.32, 10, -3, 0.45),

with theta the zenith angle of the view direction, gamma its angle to the sun and theta_s the
sun's zenith angle, times a colour that blends from ``zenith_color`` to ``horizon_color`` with
w = (1 - cos theta)^3. Below the horizon the radiance is ``ground_color`` (blended over
|y| < 0.02). This is a documented gradient model, not Preetham's spectral one.

**Sun disc**: the sun's angular radius (0.2666 deg) is far smaller than a texel of any practical
cubemap, so the disc is not baked; :func:`environment_lookup` adds it analytically with radiance
L_sun = E_sun / Omega, Omega = 2 pi (1 - cos r) (uniform disc, no limb darkening). An
:class:`Environment` struct built with ``sun_disc=False`` omits it (the renderer uses that for
rays reflected off the water, whose sun light comes from the specular lobe instead).

**Cubemap layout**: array (6, N, N) of vec3, faces +X, -X, +Y, -Y, +Z, -Z (OpenGL order); in
face f texel (row r, column c) has centre s = 2 (c + 0.5)/N - 1, t = 2 (r + 0.5)/N - 1 and looks
along +X: (1, -t, -s), -X: (-1, -t, s), +Y: (s, 1, t), -Y: (s, -1, -t), +Z: (s, -t, 1),
-Z: (-s, -t, -1). Lookups are bilinear within a face (clamped at face edges).

**Lat-long layout**: array (H, W) of vec3, row 0 = zenith (+Y); for unit d,
u = 0.5 + atan2(d_x, -d_z) / (2 pi) (u = 0.5 looks along -Z), v = acos(d_y) / pi, texel
(row, column) = (v H - 0.5, u W - 0.5), bilinear, wrapping in u and clamped in v.

**Irradiance**: E(n) = sum_lm A_l L_lm Y_lm(n), A = (pi, 2 pi / 3, pi / 4), with L_lm the
projection of the texture on the real SH basis up to l = 2 (Ramamoorthi & Hanrahan 2001).

References:
    CIE S 011/E:2003. Spatial distribution of daylight - CIE standard general sky.
    Ramamoorthi, R., Hanrahan, P. (2001). An efficient representation for irradiance
    environment maps. SIGGRAPH. doi:10.1145/383259.383317
"""

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_positive, check_range, resolve_device

from .env_maps import _sample_cube, _sample_latlong, cube_texel_direction, latlong_bilinear
from .sh9 import project_sh, sh9_basis

wp.set_module_options(KERNEL_OPTIONS)

ENV_CUBE = wp.constant(0)
ENV_LATLONG = wp.constant(1)

SUN_ANGULAR_RADIUS = math.radians(0.2666)
"""Mean angular radius of the sun seen from the Earth [rad] (0.2666 deg)."""

CIE_CLEAR_SKY = (-1.0, -0.32, 10.0, -3.0, 0.45)
"""Perez coefficients (a, b, c, d, e) of the CIE standard clear sky, type 12."""


# --------------------------------------------------------------------------------------------
# the sun


def _vec3(name: str, value, *, nonneg: bool = False) -> tuple[float, float, float]:
    arr = check_positive(name, value, allow_zero=True) if nonneg else check_finite(name, value)
    arr = np.broadcast_to(arr, (3,)) if arr.ndim == 0 else arr
    if arr.shape != (3,):
        raise WarpwaterError(f"{name} must be a scalar or an RGB triple, got shape {arr.shape}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass
class Sun:
    """A distant disc light.

    Attributes:
        direction: unit direction from the scene **towards** the sun (normalised on creation).
        irradiance: linear-RGB irradiance on a surface facing the sun [W/m^2, relative units];
            a scalar means grey.
        angular_radius: angular radius of the disc [rad] (default 0.2666 deg).
    """

    direction: tuple = (0.3, 0.6, -0.74)
    irradiance: tuple | float = 3.0
    angular_radius: float = SUN_ANGULAR_RADIUS

    def __post_init__(self):
        d = np.asarray(_vec3("sun direction", self.direction), dtype=np.float64)
        n = np.linalg.norm(d)
        if n < 1e-12:
            raise WarpwaterError(f"sun direction must be non-zero, got {tuple(d)}")
        self.direction = tuple(float(c) for c in d / n)
        self.irradiance = _vec3("sun irradiance", self.irradiance, nonneg=True)
        self.angular_radius = float(check_range("sun angular_radius", self.angular_radius, 0.0, 0.5 * math.pi,
                                                lo_open=True, hi_open=True))

    @classmethod
    def from_angles(cls, elevation_deg: float, azimuth_deg: float, irradiance=3.0,
                    angular_radius: float = SUN_ANGULAR_RADIUS) -> "Sun":
        """Sun at ``elevation_deg`` above the horizon and ``azimuth_deg`` from +X towards +Z:
        direction = (cos e cos a, sin e, cos e sin a)."""
        e = math.radians(float(check_range("elevation_deg", elevation_deg, -90.0, 90.0)))
        a = math.radians(float(check_finite("azimuth_deg", azimuth_deg)))
        return cls((math.cos(e) * math.cos(a), math.sin(e), math.cos(e) * math.sin(a)), irradiance, angular_radius)

    @property
    def disc_radiance(self) -> tuple[float, float, float]:
        """Radiance of the uniform disc, L = E / (2 pi (1 - cos r))."""
        omega = 2.0 * math.pi * (1.0 - math.cos(self.angular_radius))
        return tuple(e / omega for e in self.irradiance)


# --------------------------------------------------------------------------------------------
# device structs and functions


@wp.struct
class Environment:
    """Distant radiance: a cubemap or a lat-long texture, SH irradiance and an optional sun disc."""

    kind: int
    """ENV_CUBE (0) or ENV_LATLONG (1)."""
    cube: wp.array3d(dtype=wp.vec3)
    """(6, N, N) radiance cubemap (1x1x1 placeholder when kind is lat-long)."""
    latlong: wp.array2d(dtype=wp.vec3)
    """(H, W) radiance lat-long map (1x1 placeholder when kind is cube)."""
    sh: wp.array(dtype=wp.vec3)
    """9 irradiance coefficients A_l L_lm (already scaled by ``intensity``)."""
    intensity: float
    """Scale applied to texture lookups."""
    sun_direction: wp.vec3
    """Unit direction towards the sun."""
    sun_cos_radius: float
    """cos of the sun's angular radius."""
    sun_radiance: wp.vec3
    """Disc radiance added by environment_lookup inside the disc; 0 = no disc."""


@wp.struct
class SkyParams:
    """Parameters of :func:`daylight_sky_radiance` (see the module docstring)."""

    sun_direction: wp.vec3
    zenith_color: wp.vec3
    horizon_color: wp.vec3
    ground_color: wp.vec3
    perez_a: float
    perez_b: float
    perez_c: float
    perez_d: float
    perez_e: float


@wp.func
def _perez_phi(p: SkyParams, cos_theta: float) -> float:
    return 1.0 + p.perez_a * wp.exp(p.perez_b / wp.max(cos_theta, 1.0e-3))


@wp.func
def _perez_f(p: SkyParams, gamma: float) -> float:
    c = wp.cos(gamma)
    return 1.0 + p.perez_c * (wp.exp(p.perez_d * gamma) - wp.exp(p.perez_d * 0.5 * wp.pi)) + p.perez_e * c * c


@wp.func
def daylight_sky_radiance(p: SkyParams, direction: wp.vec3) -> wp.vec3:
    """Sky radiance along unit ``direction`` (no sun disc): CIE clear-sky luminance x colour ramp.

    L = [f(gamma) phi(theta) / (f(theta_s) phi(0))] * lerp(zenith_color, horizon_color, (1 - cos theta)^3)
    above the horizon, ``ground_color`` below it, blended for |d_y| < 0.02.
    """
    d = wp.normalize(direction)
    y_sky = wp.max(d[1], 0.0)
    cos_gamma = wp.clamp(wp.dot(d, p.sun_direction), -1.0, 1.0)
    gamma = wp.acos(cos_gamma)
    theta_s = wp.acos(wp.clamp(p.sun_direction[1], -1.0, 1.0))
    ratio = _perez_f(p, gamma) * _perez_phi(p, y_sky) / (_perez_f(p, theta_s) * _perez_phi(p, 1.0))
    w = 1.0 - y_sky
    w = w * w * w
    sky = ratio * ((1.0 - w) * p.zenith_color + w * p.horizon_color)
    s = wp.clamp((d[1] + 0.02) / 0.04, 0.0, 1.0)
    s = s * s * (3.0 - 2.0 * s)
    return s * sky + (1.0 - s) * p.ground_color


@wp.func
def environment_lookup(env: Environment, direction: wp.vec3) -> wp.vec3:
    """Distant radiance arriving from ``direction`` (any length > 0): texture x intensity + sun disc.

    The disc adds ``env.sun_radiance`` where d . sun_direction >= cos(angular radius).
    """
    d = wp.normalize(direction)
    c = wp.vec3(0.0)
    if env.kind == ENV_CUBE:
        c = _sample_cube(env.cube, d)
    else:
        c = _sample_latlong(env.latlong, d)
    c = c * env.intensity
    if wp.dot(d, env.sun_direction) >= env.sun_cos_radius:
        c = c + env.sun_radiance
    return c


@wp.func
def environment_irradiance(env: Environment, normal: wp.vec3) -> wp.vec3:
    """Irradiance E(n) = sum_k c_k Y_k(n) on a surface with unit ``normal`` (sun disc excluded),
    clamped to >= 0 (order-2 SH ringing can undershoot)."""
    n = wp.normalize(normal)
    e = wp.vec3(0.0)
    for k in range(9):
        e = e + env.sh[k] * sh9_basis(n, k)
    return wp.vec3(wp.max(e[0], 0.0), wp.max(e[1], 0.0), wp.max(e[2], 0.0))


# --------------------------------------------------------------------------------------------
# kernels


@wp.kernel
def bake_sky_cube(p: SkyParams, cube: wp.array3d(dtype=wp.vec3)):
    """Fill a (6, N, N) cubemap with :func:`daylight_sky_radiance` at texel centres."""
    f, r, c = wp.tid()
    n = cube.shape[1]
    s = 2.0 * (float(c) + 0.5) / float(n) - 1.0
    t = 2.0 * (float(r) + 0.5) / float(n) - 1.0
    cube[f, r, c] = daylight_sky_radiance(p, cube_texel_direction(f, s, t))


@wp.func
def dome_latlong_lookup(img: wp.array2d(dtype=wp.vec3), d: wp.vec3) -> wp.vec3:
    """Bilinear lookup of an OpenEXR / UsdLux lat-long map along unit dome-frame direction ``d``.

    OpenEXR convention (UsdLux DomeLight): longitude lon = atan2(d_x, d_z) (0 along +Z, pi/2
    along +X), latitude asin(d_y); column u = (pi - lon) / (2 pi) (u = 0 is lon = +pi, i.e. -Z;
    the image centre looks along +Z), row v = (pi/2 - lat) / pi (row 0 = +Y).
    """
    u = 0.5 - wp.atan2(d[0], d[2]) / (2.0 * wp.pi)
    v = wp.acos(wp.clamp(d[1], -1.0, 1.0)) / wp.pi
    return latlong_bilinear(img, u, v)


@wp.kernel
def bake_dome_cube(img: wp.array2d(dtype=wp.vec3), world_to_dome: wp.mat33, tint: wp.vec3,
                   cube: wp.array3d(dtype=wp.vec3)):
    """cube[f, r, c] = tint * latlong(R d): a dome lat-long map seen through its rotation R."""
    f, r, c = wp.tid()
    n = cube.shape[1]
    s = 2.0 * (float(c) + 0.5) / float(n) - 1.0
    t = 2.0 * (float(r) + 0.5) / float(n) - 1.0
    d = wp.normalize(world_to_dome * wp.normalize(cube_texel_direction(f, s, t)))
    cube[f, r, c] = wp.cw_mul(tint, dome_latlong_lookup(img, d))


@wp.kernel
def eval_environment(env: Environment, directions: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = environment_lookup(env, directions[i])


@wp.kernel
def eval_irradiance(env: Environment, normals: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = environment_irradiance(env, normals[i])


@wp.kernel
def eval_daylight_sky(p: SkyParams, directions: wp.array(dtype=wp.vec3), out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = daylight_sky_radiance(p, directions[i])


# --------------------------------------------------------------------------------------------
# host class


def _directions_array(name: str, directions, device) -> wp.array:
    if isinstance(directions, wp.array):
        return directions
    arr = check_finite(name, directions)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise WarpwaterError(f"{name} must have shape (N, 3), got {arr.shape}")
    if np.any(np.linalg.norm(arr, axis=1) < 1e-12):
        raise WarpwaterError(f"{name} must be non-zero vectors")
    return wp.array(arr.astype(np.float32), dtype=wp.vec3, device=device)


class EnvironmentMap:
    """Distant lighting on one device: a radiance texture, its SH irradiance and the sun disc.

    Build with :meth:`daylight`, :meth:`from_latlong` or :meth:`constant`; pass
    :meth:`struct` to kernels and read it with :func:`environment_lookup`.
    """

    def __init__(self, kind: int, texture: wp.array, intensity: float, sun: "Sun | None", device,
                 sh: np.ndarray | None = None):
        self.device = device
        self.kind = kind
        self.texture = texture
        """(6, N, N) cubemap or (H, W) lat-long map of vec3 radiance."""
        self.intensity = float(check_positive("intensity", intensity, allow_zero=True))
        self.sun = sun
        """The :class:`Sun` drawn as a disc, or None."""
        self.sh = wp.zeros(9, dtype=wp.vec3, device=device)
        """(9,) vec3 irradiance SH coefficients A_l L_lm (scaled by ``intensity``)."""
        if sh is not None:  # known exactly (constant environment)
            self.sh.assign(wp.array(np.asarray(sh, np.float32) * self.intensity, dtype=wp.vec3, device=device))
        else:
            project_sh(kind == int(ENV_CUBE), texture, self.intensity, self.sh, device)
        if kind == int(ENV_CUBE):
            self._placeholder = wp.zeros((1, 1), dtype=wp.vec3, device=device)
        else:
            self._placeholder = wp.zeros((1, 1, 1), dtype=wp.vec3, device=device)
        self._structs: dict[bool, Environment] = {}

    # -- constructors --------------------------------------------------------------------------
    @classmethod
    def daylight(cls, sun: "Sun | None" = None, *, resolution: int = 64, zenith_color=(0.025, 0.055, 0.13),
                 horizon_color=(0.12, 0.15, 0.19), ground_color=(0.10, 0.09, 0.08), intensity: float = 1.0,
                 sun_disc: bool = True, device=None) -> "EnvironmentMap":
        """Bake the CIE clear-sky gradient (module docstring) into a (6, N, N) cubemap.

        Args:
            sun: the sun whose position shapes the sky and whose disc is drawn (default :class:`Sun`()).
            resolution: cubemap face size N [texels].
            zenith_color: linear-RGB radiance at the zenith [relative units].
            horizon_color: linear-RGB colour at the horizon before the Perez brightening.
            ground_color: linear-RGB radiance below the horizon.
            intensity: scale applied to every texture lookup.
            sun_disc: draw the sun's disc in :func:`environment_lookup`.
            device: Warp device.
        """
        device = resolve_device(device)
        sun = sun if sun is not None else Sun()
        n = check_int("resolution", resolution, 2, 4096)
        p = cls.sky_params(sun, zenith_color, horizon_color, ground_color)
        cube = wp.empty((6, n, n), dtype=wp.vec3, device=device)
        wp.launch(bake_sky_cube, dim=(6, n, n), inputs=[p, cube], device=device)
        env = cls(int(ENV_CUBE), cube, intensity, sun if sun_disc else None, device)
        env.sky = p
        return env

    @staticmethod
    def sky_params(sun: "Sun", zenith_color=(0.025, 0.055, 0.13), horizon_color=(0.12, 0.15, 0.19),
                   ground_color=(0.10, 0.09, 0.08)) -> SkyParams:
        """The :class:`SkyParams` struct of :meth:`daylight` (for direct, unbaked evaluation)."""
        p = SkyParams()
        p.sun_direction = wp.vec3(*sun.direction)
        p.zenith_color = wp.vec3(*_vec3("zenith_color", zenith_color, nonneg=True))
        p.horizon_color = wp.vec3(*_vec3("horizon_color", horizon_color, nonneg=True))
        p.ground_color = wp.vec3(*_vec3("ground_color", ground_color, nonneg=True))
        p.perez_a, p.perez_b, p.perez_c, p.perez_d, p.perez_e = CIE_CLEAR_SKY
        return p

    @classmethod
    def from_latlong(cls, image, *, intensity: float = 1.0, sun: "Sun | None" = None,
                     device=None) -> "EnvironmentMap":
        """Environment from an (H, W, 3) linear-RGB radiance array (numpy) or (H, W) wp.array of vec3.

        ``sun`` (optional) adds an analytic disc; leave it None when the image already shows the sun.
        """
        device = resolve_device(device)
        if isinstance(image, wp.array):
            if image.ndim != 2 or image.dtype != wp.vec3:
                raise WarpwaterError(f"image must be a 2-D wp.array of vec3, got ndim={image.ndim}, dtype={image.dtype}")
            tex = image if image.device == device else wp.clone(image, device=device)
        else:
            arr = check_positive("image", image, allow_zero=True)
            if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
                raise WarpwaterError(f"image must have shape (H, W, 3), got {arr.shape}")
            tex = wp.array(arr.astype(np.float32), dtype=wp.vec3, device=device)
        return cls(int(ENV_LATLONG), tex, intensity, sun, device)

    @classmethod
    def from_dome(cls, image, *, rotation=None, color=(1.0, 1.0, 1.0), intensity: float = 1.0,
                  sun: "Sun | None" = None, resolution: int | None = None, device=None) -> "EnvironmentMap":
        """Bake a UsdLux DomeLight lat-long texture (OpenEXR convention, see
        :func:`dome_latlong_lookup`) into a (6, N, N) cubemap.

        Args:
            image: (H, W, 3) linear-RGB radiance (numpy), row 0 = +Y.
            rotation: 3x3 dome-to-world rotation (column convention, world = R d), e.g. the
                upper 3x3 of the transposed USD local-to-world matrix; None = identity.
            color: RGB tint (DomeLight ``inputs:color``).
            intensity: scale (``inputs:intensity`` * 2^``inputs:exposure``).
            sun: an optional analytic sun disc (a DistantLight beside the dome).
            resolution: face size N; default max(16, min(512, W / 4)).
            device: Warp device.
        """
        device = resolve_device(device)
        arr = check_positive("image", image, allow_zero=True)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise WarpwaterError(f"image must have shape (H, W, 3), got {arr.shape}")
        n = max(16, min(512, arr.shape[1] // 4)) if resolution is None else check_int("resolution", resolution, 2, 4096)
        r = np.eye(3) if rotation is None else check_finite("rotation", rotation)
        if r.shape != (3, 3):
            raise WarpwaterError(f"rotation must be 3x3, got shape {r.shape}")
        # orthonormalise (a scaled dome transform must not scale radiance); world -> dome = R^-1
        u, _, vt = np.linalg.svd(r)
        world_to_dome = (u @ vt).T
        img = wp.array(arr.astype(np.float32), dtype=wp.vec3, device=device)
        cube = wp.empty((6, n, n), dtype=wp.vec3, device=device)
        wp.launch(bake_dome_cube, dim=(6, n, n), device=device,
                  inputs=[img, wp.mat33(*world_to_dome.astype(np.float32).ravel()),
                          wp.vec3(*_vec3("color", color, nonneg=True)), cube])
        return cls(int(ENV_CUBE), cube, intensity, sun, device)

    @classmethod
    def constant(cls, color=(0.0, 0.0, 0.0), *, sun: "Sun | None" = None, device=None) -> "EnvironmentMap":
        """Uniform radiance ``color`` from every direction (a 1x1 lat-long map; E(n) = pi L exactly)."""
        device = resolve_device(device)
        c = np.asarray(_vec3("color", color, nonneg=True), dtype=np.float64)
        tex = wp.array(c.reshape(1, 1, 3).astype(np.float32), dtype=wp.vec3, device=device)
        sh = np.zeros((9, 3))
        sh[0] = math.pi * c * (4.0 * math.pi * 0.282095)  # A_0 L_00, L_00 = L * 4 pi Y_00
        return cls(int(ENV_LATLONG), tex, 1.0, sun, device, sh=sh)

    # -- device access -------------------------------------------------------------------------
    def struct(self, sun_disc: bool = True) -> Environment:
        """The :class:`Environment` struct; ``sun_disc=False`` leaves out the disc."""
        key = bool(sun_disc) and self.sun is not None
        if key not in self._structs:
            e = Environment()
            e.kind = self.kind
            if self.kind == int(ENV_CUBE):
                e.cube, e.latlong = self.texture, self._placeholder
            else:
                e.cube, e.latlong = self._placeholder, self.texture
            e.sh = self.sh
            e.intensity = self.intensity
            if self.sun is not None:
                e.sun_direction = wp.vec3(*self.sun.direction)
                e.sun_cos_radius = math.cos(self.sun.angular_radius)
            else:
                e.sun_direction = wp.vec3(0.0, 1.0, 0.0)
                e.sun_cos_radius = 2.0
            e.sun_radiance = wp.vec3(*self.sun.disc_radiance) if key else wp.vec3(0.0)
            if not key:
                e.sun_cos_radius = 2.0  # never inside
            self._structs[key] = e
        return self._structs[key]

    def lookup(self, directions, sun_disc: bool = True) -> wp.array:
        """:func:`environment_lookup` at (N, 3) directions; returns a device array of vec3."""
        d = _directions_array("directions", directions, self.device)
        out = wp.empty(d.shape[0], dtype=wp.vec3, device=self.device)
        wp.launch(eval_environment, dim=d.shape[0], inputs=[self.struct(sun_disc), d, out], device=self.device)
        return out

    def irradiance(self, normals) -> wp.array:
        """:func:`environment_irradiance` at (N, 3) normals; returns a device array of vec3."""
        d = _directions_array("normals", normals, self.device)
        out = wp.empty(d.shape[0], dtype=wp.vec3, device=self.device)
        wp.launch(eval_irradiance, dim=d.shape[0], inputs=[self.struct(False), d, out], device=self.device)
        return out
