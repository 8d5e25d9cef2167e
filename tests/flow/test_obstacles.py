"""Waterline polygons of meshes cut by the water plane (obstacles for the flow generator).

References are exact float64 geometry: a box turned about y cuts in its rectangle (area
4 hx hz, every vertex on the rectangle's outline); a polyhedral sphere in a convex polygon whose
vertices lie on the cut circle's radius sqrt(r^2 - h^2) or inside it by at most the chord sag.
Tolerances: float32 vertex positions of meshes a few metres across (~1e-6 m).
"""

import numpy as np
import pytest

from warpwater.core import WarpwaterError
from warpwater.flow.obstacles import waterline_polygons


def box_mesh(center, half, angle):
    s = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64) * half
    c, si = np.cos(angle), np.sin(angle)
    rot = np.array([[c, 0, si], [0, 1, 0], [-si, 0, c]])
    pts = s @ rot.T + center
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c_, d in quads for t in ((a, b, c_), (a, c_, d))]
    return pts, np.array(tris), rot


def uv_sphere(center, r, n_lat=12, n_lon=24):
    pts = [(0, r, 0), (0, -r, 0)]
    for i in range(1, n_lat):
        th = np.pi * i / n_lat
        for j in range(n_lon):
            ph = 2 * np.pi * j / n_lon
            pts.append((r * np.sin(th) * np.cos(ph), r * np.cos(th), r * np.sin(th) * np.sin(ph)))
    ring = lambda i, j: 2 + (i - 1) * n_lon + j % n_lon  # noqa: E731
    tris = []
    for j in range(n_lon):
        tris.append((0, ring(1, j + 1), ring(1, j)))
        tris.append((1, ring(n_lat - 1, j), ring(n_lat - 1, j + 1)))
        for i in range(1, n_lat - 1):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j)
            tris += [(a, b, c), (a, c, d)]
    return np.array(pts) + center, np.array(tris)


def shoelace(p):
    return 0.5 * abs(np.dot(p[:, 0], np.roll(p[:, 1], -1)) - np.dot(p[:, 1], np.roll(p[:, 0], -1)))


def test_turned_box_cuts_in_its_rectangle(rng):
    half = rng.uniform(0.3, 2.0, 3)
    center = rng.uniform(-5, 5, 3)
    pts, tris, rot = box_mesh(center, half, rng.uniform(-np.pi, np.pi))
    level = center[1] + rng.uniform(-0.9, 0.9) * half[1]
    (poly,) = waterline_polygons(pts, tris, level)
    assert shoelace(poly) == pytest.approx(4 * half[0] * half[2], rel=1e-5)
    local = (np.c_[poly[:, 0], np.zeros(len(poly)), poly[:, 1]] - center) @ rot  # box frame
    on_outline = np.minimum(np.abs(np.abs(local[:, 0]) - half[0]), np.abs(np.abs(local[:, 2]) - half[2]))
    assert on_outline.max() < 1e-5
    assert np.all(np.abs(local[:, [0, 2]]) <= half[[0, 2]] + 1e-5)


def test_sphere_cut_and_two_loops(rng):
    r = rng.uniform(0.5, 2.0)
    c1, c2 = np.array([0.0, 0.0, 0.0]), np.array([3 * r, 0.0, 0.0])
    p1, t1 = uv_sphere(c1 + [0, rng.uniform(-0.3, 0.3) * r, 0], r)
    p2, t2 = uv_sphere(c2, r)
    level = 0.0
    loops = waterline_polygons(np.vstack([p1, p2]), np.vstack([t1, t2 + len(p1)]), level)
    assert len(loops) == 2
    for poly, pc in zip(sorted(loops, key=lambda p: p[:, 0].mean()), (p1, p2)):
        centre = pc[:2].mean(axis=0)  # the poles' midpoint is the sphere's centre
        rad = np.hypot(poly[:, 0] - centre[0], poly[:, 1] - centre[2])
        exact = np.sqrt(r**2 - (level - centre[1]) ** 2)
        sag = r * (1 - np.cos(np.pi / 12))  # a facet's chord sits at most this far inside the sphere
        assert rad.max() <= exact + 1e-5 and rad.min() >= exact - 2 * sag


def test_no_cut_and_open_mesh(rng):
    pts, tris, _ = box_mesh(np.array([0.0, 2.0, 0.0]), np.array([1.0, 0.5, 1.0]), 0.3)
    assert waterline_polygons(pts, tris, 0.0) == []  # entirely above the water
    crossing = [k for k, t in enumerate(tris) if np.ptp(pts[t, 1] - 2.0) > 0]
    open_tris = np.delete(tris, crossing[0], axis=0)
    with pytest.raises(WarpwaterError, match="does not close"):
        waterline_polygons(pts, open_tris, 2.0)
    with pytest.raises(WarpwaterError, match="indices"):
        waterline_polygons(pts, tris + 100, 2.0)
    with pytest.raises(WarpwaterError, match="points"):
        waterline_polygons(np.full((8, 3), np.nan), tris, 2.0)


def _usd_points(pts):
    return ", ".join(f"({x:.9g}, {y:.9g}, {z:.9g})" for x, y, z in pts)


def river_stage(tmp_path, mesh_pts, tris, offset, targets="</World/Rock>", model="flow", name="r.usda"):
    """A flow-model river (water prim moved by ``offset``) with a rock mesh given in world space."""
    text = f'''#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World"
{{
    def Xform "River"
    {{
        custom token warpwater:model = "{model}"
        custom double2[] warpwater:centerline = [(-10, 0), (10, 0)]
        custom double warpwater:width = 8.0
        custom double warpwater:speed = 1.0
        custom double2 warpwater:flow_size = (20, 10)
        custom int2 warpwater:flow_resolution = (81, 41)
        custom double warpwater:level = 0.25
        rel warpwater:obstacles = [{targets}]
        double3 xformOp:translate = ({offset[0]:.9g}, {offset[1]:.9g}, {offset[2]:.9g})
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
    def Xform "Rocks"
    {{
        def Mesh "Rock"
        {{
            int[] faceVertexCounts = [{", ".join("3" for _ in tris)}]
            int[] faceVertexIndices = [{", ".join(str(int(i)) for i in np.ravel(tris))}]
            point3f[] points = [{_usd_points(mesh_pts)}]
        }}
    }}
}}
'''
    path = tmp_path / name
    path.write_text(text.replace("</World/Rock>", "</World/Rocks>"))
    return str(path)


def test_usd_obstacles_relationship(tmp_path, rng):
    """``rel warpwater:obstacles`` -> the targets' meshes, moved into the water prim's frame and cut
    at its warpwater:level, become polygon obstacles: the generated current is ~0 inside the rock."""
    pytest.importorskip("pxr")
    from warpwater.scene import load_scene

    offset = rng.uniform(-1, 1, 3)
    half = np.array([1.0, 1.0, rng.uniform(0.5, 1.0)])
    centre_local = np.array([rng.uniform(-3, 3), 0.25, rng.uniform(-1, 1)])
    pts, tris, _ = box_mesh(centre_local + offset, half, rng.uniform(-1, 1))  # world space
    scene = load_scene(river_stage(tmp_path, pts, tris, offset))
    model = scene.water[0].model
    attrs = model.to_attributes()
    counts = attrs["obstacle_polygon_counts"]
    assert len(counts) == 1
    assert shoelace(attrs["obstacle_polygon_points"]) == pytest.approx(4 * half[0] * half[2], rel=1e-4)
    inside = model.flow.sample(np.array([centre_local[[0, 2]]]))  # the flow map's own (local) frame
    assert np.linalg.norm(inside) < 0.05
    # bad input: clear errors naming the relationship and the prim
    with pytest.raises(WarpwaterError, match="targets /World/Nope, which is not a prim"):
        load_scene(river_stage(tmp_path, pts, tris, offset, targets="</World/Nope>", name="a.usda"))
    with pytest.raises(WarpwaterError, match="needs warpwater:model = 'flow'"):
        load_scene(river_stage(tmp_path, pts, tris, offset, model="sines", name="b.usda"))
    high = pts + [0.0, 5.0, 0.0]
    with pytest.raises(WarpwaterError, match="does not reach through the water surface"):
        load_scene(river_stage(tmp_path, high, tris, offset, name="c.usda"))
