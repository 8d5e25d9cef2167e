"""float64 numpy references and tiny scene builders shared by the render tests (no Warp maths)."""

import numpy as np
import warp as wp

from warpwater.render import Material, SceneMesh


def quad_mesh(corners, device) -> wp.Mesh:
    """wp.Mesh of the quad (c0, c1, c2, c3) as triangles (0, 1, 2), (0, 2, 3)."""
    pts = np.asarray(corners, dtype=np.float32)
    idx = np.array([0, 1, 2, 0, 2, 3], dtype=np.int32)
    return wp.Mesh(points=wp.array(pts, dtype=wp.vec3, device=device),
                   indices=wp.array(idx, dtype=wp.int32, device=device))


def horizontal_quad(y, half=50.0, cx=0.0, cz=0.0, device="cpu", up=True) -> wp.Mesh:
    """Square at height y; counter-clockwise seen from above (face normal +Y) when ``up``."""
    c = [(cx - half, y, cz - half), (cx - half, y, cz + half), (cx + half, y, cz + half), (cx + half, y, cz - half)]
    if not up:
        c = c[::-1]
    return quad_mesh(c, device)


def flat_water(level, device, half=50.0):
    """Flat water quad with +Y vertex normals."""
    mesh = horizontal_quad(level, half, device=device)
    normals = wp.array(np.tile([0.0, 1.0, 0.0], (4, 1)).astype(np.float32), dtype=wp.vec3, device=device)
    return mesh, normals


def emissive(mesh, color) -> SceneMesh:
    return SceneMesh(mesh, Material(diffuse=(0.0, 0.0, 0.0), emissive=color))


def np_camera(position, target, up, focal, h_ap, width, height, v_ap=None):
    """Camera basis and tan half-angles in float64, straight from the USD definition."""
    position = np.asarray(position, np.float64)
    f = np.asarray(target, np.float64) - position
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(up, np.float64))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    fov_x = 2.0 * np.arctan(h_ap / (2.0 * focal))
    v_ap = h_ap * height / width if v_ap is None else v_ap
    fov_y = 2.0 * np.arctan(v_ap / (2.0 * focal))
    return dict(o=position, r=r, u=u, f=f, tx=np.tan(fov_x / 2), ty=np.tan(fov_y / 2), W=width, H=height)


def np_ray(cam, i, j):
    """Unit direction through the centre of pixel (row i, column j)."""
    x = 2.0 * (j + 0.5) / cam["W"] - 1.0
    y = 1.0 - 2.0 * (i + 0.5) / cam["H"]
    d = cam["f"] + x * cam["tx"] * cam["r"] + y * cam["ty"] * cam["u"]
    return d / np.linalg.norm(d)


def np_project(cam, p):
    """Continuous (row, column) of world point p via the angles to the optical axis."""
    q = np.asarray(p, np.float64) - cam["o"]
    z = q @ cam["f"]
    ang_x = np.arctan2(q @ cam["r"], z)  # horizontal angle
    ang_y = np.arctan2(q @ cam["u"], z)
    col = (np.tan(ang_x) / cam["tx"] + 1.0) * 0.5 * cam["W"]
    row = (1.0 - np.tan(ang_y) / cam["ty"]) * 0.5 * cam["H"]
    return row, col


def np_refract(d, n, eta):
    """Snell's law in float64 (n on the incident side); None under total internal reflection."""
    d = np.asarray(d, np.float64)
    n = np.asarray(n, np.float64)
    cos_i = -d @ n
    k = 1.0 - eta * eta * (1.0 - cos_i * cos_i)
    if k < 0.0:
        return None
    return eta * d + (eta * cos_i - np.sqrt(k)) * n


def np_fresnel(cos_i, n1, n2):
    """Exact unpolarised Fresnel reflectance (float64); 1 under TIR."""
    sin2_t = (n1 / n2) ** 2 * (1.0 - cos_i**2)
    if sin2_t >= 1.0:
        return 1.0
    cos_t = np.sqrt(1.0 - sin2_t)
    rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t)
    rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t)
    return 0.5 * (rs * rs + rp * rp)
