"""Test geometry: hollow hulls (an open-top box barge, a V-hull) and their closed dry volumes."""

import numpy as np

BOX_QUADS = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def box_mesh(lo, hi):
    """Closed outward-wound box between corners lo and hi (8 vertices, 12 triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    f = [t for a, b, c, d in BOX_QUADS for t in ((a, b, c), (a, c, d))]
    return v, np.asarray(f, np.int64)


def merge(meshes):
    vs, fs, n = [], [], 0
    for v, f in meshes:
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def barge(length, beam, height, wall, gap=1e-4):
    """Open-top box barge centred on x = z = 0 with its keel at y = 0: five wall slabs of
    thickness ``wall`` (disjoint by ``gap``, each closed), and its dry volume, the outer box."""
    L, B, H, t = length / 2, beam / 2, height, wall
    slabs = [box_mesh((-L, 0, -B), (L, t, B)),                              # bottom
             box_mesh((-L, t + gap, -B), (L, H, -B + t)),                   # side walls
             box_mesh((-L, t + gap, B - t), (L, H, B)),
             box_mesh((-L, t + gap, -B + t + gap), (-L + t, H, B - t - gap)),  # end walls
             box_mesh((L - t, t + gap, -B + t + gap), (L, H, B - t - gap))]
    return merge(slabs), box_mesh((-L, 0, -B), (L, H, B))


def prism(section, length):
    """Closed outward-wound prism along x (from -length/2 to length/2) of a convex polygon
    ``section`` ((N, 2) in (y, z), either orientation)."""
    s = np.asarray(section, float)
    area = 0.5 * np.sum(s[:, 0] * np.roll(s[:, 1], -1) - np.roll(s[:, 0], -1) * s[:, 1])
    if area < 0:  # counter-clockwise in (y, z) = seen from +x
        s = s[::-1]
    n = len(s)
    v = np.concatenate([np.column_stack([np.full(n, -length / 2), s]), np.column_stack([np.full(n, length / 2), s])])
    f = []
    for i in range(n):
        j = (i + 1) % n
        f += [(i, n + j, n + i), (i, j, n + j)]
    for i in range(1, n - 1):
        f += [(n, n + i, n + i + 1), (0, i + 1, i)]
    return v, np.asarray(f, np.int64)


def v_section_volume(height, beam, length, draft):
    """Float64 submerged volume of the V prism (keel at y = 0) at ``draft``: L d^2 B / (2 H)."""
    d = np.clip(draft, 0.0, height)
    return length * d * d * beam / (2.0 * height)


def v_hull(length, beam, height, wall, gap=1e-4):
    """V-hull of triangular section (keel at y = 0, beam at the deck line y = height): two plank
    prisms of thickness ~``wall`` as the solid, and its dry volume, the closed triangular prism."""
    b = beam / 2
    dry = prism([(0.0, 0.0), (height, b), (height, -b)], length)
    right = [(0.0, gap), (height, b), (height, b - wall), (wall, gap)]
    left = [(y, -z) for y, z in right]
    return merge([prism(right, length), prism(left, length)]), dry
