"""Meshes from OBJ / STL / GLB through trimesh, and their use as scenery."""

import os

import numpy as np
import pytest

from warpwater.core import WarpwaterError
from warpwater.io.meshes import check_mesh, load_mesh, mesh_data_from_file

trimesh = pytest.importorskip("trimesh")


def _signature(points, faces):
    """Order-independent geometry: sorted triangle centroids and total area (float64)."""
    p = np.asarray(points, np.float64)[faces]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    c = p.mean(axis=1)
    return c[np.lexsort(c.T)], area


@pytest.mark.parametrize("ext", [".obj", ".stl", ".glb"])
def test_load_mesh_round_trip(tmp_path, rng, ext):
    ext_ = rng.uniform(0.2, 3.0, 3)
    box = trimesh.creation.box(extents=ext_)
    box.apply_translation(rng.uniform(-5, 5, 3))
    path = tmp_path / f"box{ext}"
    box.export(path)
    points, faces = load_mesh(path)
    assert points.dtype == np.float32 and faces.dtype == np.int32 and faces.shape == (12, 3)
    c, area = _signature(points, faces)
    c_ref, area_ref = _signature(box.vertices, box.faces)
    np.testing.assert_allclose(c, c_ref, atol=1e-5)  # float32 files (STL, GLB)
    assert area == pytest.approx(area_ref, rel=1e-5)
    assert area_ref == pytest.approx(2 * (ext_[0] * ext_[1] + ext_[1] * ext_[2] + ext_[0] * ext_[2]))


def test_load_mesh_errors(tmp_path):
    with pytest.raises(WarpwaterError, match="mesh file .*nope.obj' does not exist"):
        load_mesh(tmp_path / "nope.obj")
    (tmp_path / "m.fbx").write_text("x")
    with pytest.raises(WarpwaterError, match=r"unsupported extension '.fbx'; supported: .obj, .stl, .glb"):
        load_mesh(tmp_path / "m.fbx")
    (tmp_path / "empty.obj").write_text("# nothing here\n")
    with pytest.raises(WarpwaterError, match="holds no triangles|is empty"):
        load_mesh(tmp_path / "empty.obj")
    (tmp_path / "bad.glb").write_bytes(b"not a gltf at all" * 8)
    with pytest.raises(WarpwaterError, match="could not be read as a GLB mesh"):
        load_mesh(tmp_path / "bad.glb")
    os.mkdir(tmp_path / "dir.obj")
    with pytest.raises(WarpwaterError, match="it is a folder"):
        load_mesh(tmp_path / "dir.obj")


def test_check_mesh():
    pts = np.array([(0, 0, 0), (1, 0, 0), (0, 0, 1), (0, 0, -1), (0, 1, 0)], float)
    fin = np.array([(0, 1, 2), (0, 1, 3), (0, 1, 4)])
    check_mesh(pts, fin, "fin")  # fine as scenery
    with pytest.raises(WarpwaterError, match=r"fin is not manifold: 1 edge.*\(up to 3\)"):
        check_mesh(pts, fin, "fin", manifold=True)
    with pytest.raises(WarpwaterError, match="is empty"):
        check_mesh(np.zeros((0, 3)), np.zeros((0, 3), int), "nothing")
    with pytest.raises(WarpwaterError, match=r"face indices must lie in \[0, 4\], got \[0, 7\]"):
        check_mesh(pts, [(0, 1, 7)], "m")
    with pytest.raises(WarpwaterError, match="must be finite"):
        check_mesh(np.full((3, 3), np.nan), [(0, 1, 2)], "m")


def test_mesh_file_as_scenery_is_rendered_where_it_projects(tmp_path, rng):
    """A box loaded from an OBJ, moved by local_to_world, seen from the side: the centre pixel's
    depth is the distance to its near face, and it carries the file's colour."""
    from warpwater.io import CameraSpec
    from warpwater.render.scene_adapter import SceneRenderer
    from warpwater.scene import Scene

    half = float(rng.uniform(0.3, 1.0))
    trimesh.creation.box(extents=(2 * half,) * 3).export(tmp_path / "crate.obj")
    m = np.eye(4)
    m[3, :3] = (0.0, 2.0, 5.0)  # row-vector translation
    crate = mesh_data_from_file(tmp_path / "crate.obj", color=(0.9, 0.2, 0.1), local_to_world=m)
    assert crate.path == "/World/crate"
    cam = CameraSpec(position=(0.0, 2.0, -3.0), target=(0.0, 2.0, 5.0), focal_length=50.0)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = SceneRenderer(Scene(water=[], camera=cam, meshes=[crate]), 9, 7, "cpu")
    _, buf = r.render(0.0)
    assert buf["material_id"].numpy()[3, 4] == 0
    assert buf["depth"].numpy()[3, 4] == pytest.approx(8.0 - half, abs=1e-5)
    assert r.render_scene.meshes[0].material.diffuse == pytest.approx((0.9, 0.2, 0.1))
