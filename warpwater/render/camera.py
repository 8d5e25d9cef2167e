"""Pinhole camera as a ``@wp.struct``, built the way a USD ``Camera`` prim defines it.

A USD camera gives ``focalLength`` and ``horizontalAperture`` / ``verticalAperture`` in the
same length unit (nominally millimetres; only their ratio matters), and the field of view is

    FOV_x = 2 atan(horizontalAperture / (2 focalLength)),
    FOV_y = 2 atan(verticalAperture / (2 focalLength)).

The camera looks along ``forward`` (USD: the camera's local -Z axis) with ``up`` its local +Y.
The apertures map exactly onto the image; nothing is conformed, so if the aperture aspect
ratio differs from ``width / height`` the pixels are not square.

Pixel convention: pixel (i, j) is row i (0 at the **top**) and column j (0 at the left), the
order of an ``(H, W)`` array and of a 2-D launch over ``(height, width)``. Rays go through pixel
centres: normalised device coordinates x = 2 (j + 0.5) / W - 1, y = 1 - 2 (i + 0.5) / H.
"""

import math

import numpy as np
import warp as wp

from ..core import WarpwaterError, check_finite, check_int, check_positive


@wp.struct
class Camera:
    """Pinhole camera: world position, orthonormal basis and image size."""

    position: wp.vec3
    """Centre of projection [m]."""
    right: wp.vec3
    """Unit image +x axis in world space."""
    up: wp.vec3
    """Unit image +y axis (towards row 0) in world space."""
    forward: wp.vec3
    """Unit viewing direction in world space."""
    tan_half_fov_x: float
    """tan(FOV_x / 2) = horizontalAperture / (2 focalLength)."""
    tan_half_fov_y: float
    """tan(FOV_y / 2) = verticalAperture / (2 focalLength)."""
    width: int
    """Image width W [pixels]."""
    height: int
    """Image height H [pixels]."""


@wp.func
def camera_ray(cam: Camera, i: int, j: int):
    """Primary ray through the centre of pixel (row i, column j).

    d = normalize(forward + x tan(FOV_x/2) right + y tan(FOV_y/2) up) with
    x = 2 (j + 0.5) / W - 1 and y = 1 - 2 (i + 0.5) / H.

    Returns:
        (origin, direction): the camera position [m] and the unit ray direction.
    """
    x = 2.0 * (float(j) + 0.5) / float(cam.width) - 1.0
    y = 1.0 - 2.0 * (float(i) + 0.5) / float(cam.height)
    d = cam.forward + (x * cam.tan_half_fov_x) * cam.right + (y * cam.tan_half_fov_y) * cam.up
    return cam.position, wp.normalize(d)


@wp.func
def camera_project(cam: Camera, p: wp.vec3) -> wp.vec3:
    """Project world point ``p`` [m] to continuous pixel coordinates; inverse of :func:`camera_ray`.

    Returns:
        (row, column, z): row = H (1 - y) / 2 and column = W (x + 1) / 2 with
        x = (q . right) / (z tan(FOV_x/2)), y = (q . up) / (z tan(FOV_y/2)), q = p - position,
        z = q . forward the depth along the view axis [m]. Pixel (i, j) covers
        [i, i + 1) x [j, j + 1); points behind the camera (z <= 0) return (-1, -1, z).
    """
    q = p - cam.position
    z = wp.dot(q, cam.forward)
    if z <= 0.0:
        return wp.vec3(-1.0, -1.0, z)
    x = wp.dot(q, cam.right) / (z * cam.tan_half_fov_x)
    y = wp.dot(q, cam.up) / (z * cam.tan_half_fov_y)
    return wp.vec3(0.5 * (1.0 - y) * float(cam.height), 0.5 * (x + 1.0) * float(cam.width), z)


@wp.func
def tile_pixel(tid: int, w: int, tile_h: int, tile_w: int):
    """Pixel (i, j) of thread ``tid`` of a 1-D launch over an image ``w`` pixels wide: row-major
    when ``tile_h`` <= 1, else in tiles of ``tile_h`` x ``tile_w`` pixels (row-major inside a
    tile, tiles row-major), so that a warp or a block covers a compact patch; threads past the
    image's edge get i >= height or j >= w (:func:`tile_launch_size`)."""
    if tile_h <= 1:
        return tid // w, tid % w
    n = tile_h * tile_w
    tiles_x = (w + tile_w - 1) // tile_w
    tile = tid // n
    lane = tid % n
    return (tile // tiles_x) * tile_h + lane // tile_w, (tile % tiles_x) * tile_w + lane % tile_w


def tile_launch_size(h: int, w: int, tile_h: int, tile_w: int) -> int:
    """Threads of a :func:`tile_pixel` launch over an (h, w) image (whole tiles)."""
    if tile_h <= 1:
        return h * w
    return -(-h // tile_h) * tile_h * -(-w // tile_w) * tile_w


def _basis(forward, up) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f = np.asarray(forward, dtype=np.float64)
    fn = np.linalg.norm(f)
    if fn < 1e-12:
        raise WarpwaterError(f"camera forward direction must be non-zero, got {f}")
    f = f / fn
    u = np.asarray(up, dtype=np.float64)
    r = np.cross(f, u)
    rn = np.linalg.norm(r)
    if rn < 1e-9 * max(np.linalg.norm(u), 1e-30):
        raise WarpwaterError(f"camera up {u} must not be parallel to the viewing direction {f}")
    r = r / rn
    return r, np.cross(r, f), f


def _make(position, right, up, forward, focal_length, horizontal_aperture, vertical_aperture,
          width, height) -> Camera:
    width = check_int("width", width, 1, 1 << 15)
    height = check_int("height", height, 1, 1 << 15)
    focal = float(check_positive("focal_length", focal_length))
    h_ap = float(check_positive("horizontal_aperture", horizontal_aperture))
    if vertical_aperture is None:
        v_ap = h_ap * height / width
    else:
        v_ap = float(check_positive("vertical_aperture", vertical_aperture))
    cam = Camera()
    cam.position = wp.vec3(*(float(c) for c in position))
    cam.right = wp.vec3(*(float(c) for c in right))
    cam.up = wp.vec3(*(float(c) for c in up))
    cam.forward = wp.vec3(*(float(c) for c in forward))
    cam.tan_half_fov_x = h_ap / (2.0 * focal)
    cam.tan_half_fov_y = v_ap / (2.0 * focal)
    cam.width = width
    cam.height = height
    return cam


def make_camera(position, target, up=(0.0, 1.0, 0.0), *, focal_length: float = 50.0,
                horizontal_aperture: float = 20.955, vertical_aperture: float | None = None,
                width: int = 160, height: int = 90) -> Camera:
    """Camera at ``position`` [m] looking at ``target`` [m] (USD defaults for the lens).

    Args:
        position: centre of projection (3,) [m].
        target: a point on the optical axis (3,) [m]; must differ from ``position``.
        up: approximate up direction; orthogonalised against the view direction.
        focal_length: USD ``focalLength`` [mm].
        horizontal_aperture: USD ``horizontalAperture`` [mm]; FOV_x = 2 atan(h / (2 f)).
        vertical_aperture: USD ``verticalAperture`` [mm]; None gives square pixels,
            ``horizontal_aperture * height / width``.
        width: image width [pixels].
        height: image height [pixels].
    """
    position = check_finite("position", position).reshape(-1)
    target = check_finite("target", target).reshape(-1)
    up = check_finite("up", up).reshape(-1)
    for name, v in (("position", position), ("target", target), ("up", up)):
        if v.shape != (3,):
            raise WarpwaterError(f"{name} must be a 3-vector, got shape {v.shape}")
    if np.linalg.norm(target - position) < 1e-9 * (1.0 + np.linalg.norm(position)):
        raise WarpwaterError(f"target {target} must differ from the camera position {position}")
    r, u, f = _basis(target - position, up)
    return _make(position, r, u, f, focal_length, horizontal_aperture, vertical_aperture, width, height)


def make_camera_from_transform(matrix, *, focal_length: float = 50.0, horizontal_aperture: float = 20.955,
                               vertical_aperture: float | None = None, width: int = 160,
                               height: int = 90) -> Camera:
    """Camera from a USD local-to-world matrix (row-vector convention, translation in row 3).

    The camera looks along the matrix's -Z row with its +Y row as up; scale is ignored.
    """
    m = check_finite("matrix", matrix)
    if m.shape != (4, 4):
        raise WarpwaterError(f"matrix must be 4x4, got shape {m.shape}")
    position = m[3, :3]
    r, u, f = _basis(-m[2, :3], m[1, :3])
    return _make(position, r, u, f, focal_length, horizontal_aperture, vertical_aperture, width, height)


def field_of_view(aperture: float, focal_length: float) -> float:
    """FOV = 2 atan(aperture / (2 focal_length)) [rad]."""
    return 2.0 * math.atan(float(aperture) / (2.0 * float(focal_length)))
