"""Triangle meshes from OBJ / STL / GLB / glTF / PLY / OFF files (through trimesh, imported lazily).

:func:`load_mesh` returns plain numpy arrays; :func:`mesh_data_from_file` wraps them as a
:class:`warpwater.io.MeshData` that can go into ``Scene.meshes`` (rendered by
``warpwater.render.scene_adapter`` and carried into stages written by ``simulate``).
Multi-mesh files (a GLB scene) are flattened to one mesh in the file's world frame.
"""

from __future__ import annotations

import os

import numpy as np

from ..core import WarpwaterError, check_finite
from .usd_read import MeshData

MESH_EXTENSIONS = (".obj", ".stl", ".glb", ".gltf", ".ply", ".off")


def check_mesh(points, faces, where: str = "mesh", manifold: bool = False):
    """Validate a triangle mesh; return (points float32 (V, 3), faces int32 (F, 3)).

    Raises WarpwaterError for an empty mesh, non-finite points, indices out of range, a mesh
    whose triangles all have zero area and, with ``manifold``, edges shared by more than two
    triangles (a water surface must be a 2-manifold: each edge separates air from water once).
    """
    pts = check_finite(f"{where} points", points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise WarpwaterError(f"{where}: points must have shape (V, 3), got {pts.shape}")
    f = np.asarray(faces)
    if f.size == 0 or pts.shape[0] == 0:
        raise WarpwaterError(f"{where} is empty ({pts.shape[0]} points, {f.size // 3 if f.ndim else 0} "
                             "triangles); a mesh needs at least one triangle")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise WarpwaterError(f"{where}: faces must be integer triangles of shape (F, 3), got {f.dtype} {f.shape}")
    if f.min() < 0 or f.max() >= pts.shape[0]:
        raise WarpwaterError(f"{where}: face indices must lie in [0, {pts.shape[0] - 1}], got "
                             f"[{f.min()}, {f.max()}]")
    p = pts[f]
    area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    if not np.any(area2 > 0.0):
        raise WarpwaterError(f"{where}: all {f.shape[0]} triangles have zero area")
    if manifold:
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        bad = int(np.count_nonzero(counts > 2))
        if bad:
            raise WarpwaterError(f"{where} is not manifold: {bad} edge(s) are shared by more than two triangles "
                                 f"(up to {counts.max()}); a water surface must separate air from water")
    return pts.astype(np.float32), f.astype(np.int32)


def load_mesh(path: str | os.PathLike):
    """Read a triangle mesh file with trimesh.

    Args:
        path: .obj, .stl, .glb, .gltf, .ply or .off file.

    Returns:
        (points, faces): float32 (V, 3) [file units, taken as m] and int32 (F, 3)
        (polygons are triangulated by trimesh; scene files are flattened with their transforms).

    Raises:
        WarpwaterError: missing file, unsupported extension, unreadable or empty mesh.
    """
    path = os.fspath(path)
    where = f"mesh file {path!r}"
    if not os.path.isfile(path):
        raise WarpwaterError(f"{where} does not exist" + (" (it is a folder)" if os.path.isdir(path) else ""))
    ext = os.path.splitext(path)[1].lower()
    if ext not in MESH_EXTENSIONS:
        raise WarpwaterError(f"{where}: unsupported extension {ext!r}; supported: {', '.join(MESH_EXTENSIONS)}")
    try:
        import trimesh
    except ImportError:
        raise WarpwaterError(f"{where}: loading mesh files needs trimesh (pip install trimesh)") from None
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise WarpwaterError(f"{where} could not be read as a {ext[1:].upper()} mesh: {msg}") from None
    if isinstance(loaded, list):  # some loaders return several meshes
        loaded = trimesh.util.concatenate(loaded) if loaded else None
    faces = getattr(loaded, "faces", None)
    vertices = getattr(loaded, "vertices", None)
    if faces is None or vertices is None or len(faces) == 0:
        raise WarpwaterError(f"{where} holds no triangles")
    return check_mesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64), where)


def mesh_data_from_file(path: str | os.PathLike, color=(0.5, 0.5, 0.5), local_to_world=None,
                        prim_path: str | None = None, emissive_color=(0.0, 0.0, 0.0)) -> MeshData:
    """A :class:`MeshData` (scenery) from a mesh file.

    Args:
        path: the mesh file (see :func:`load_mesh`).
        color: diffuse albedo, linear RGB in [0, 1].
        local_to_world: optional (4, 4) matrix, row-vector convention (world = [p, 1] @ M).
        prim_path: the USD prim path it gets when written (default /World/<file stem>).
        emissive_color: emitted radiance, linear RGB >= 0.
    """
    points, faces = load_mesh(path)
    m = np.eye(4) if local_to_world is None else check_finite("local_to_world", local_to_world)
    if m.shape != (4, 4):
        raise WarpwaterError(f"local_to_world must be 4x4, got shape {m.shape}")
    c = check_finite("color", color)
    e = check_finite("emissive_color", emissive_color)
    if c.shape != (3,) or c.min() < 0.0 or c.max() > 1.0:
        raise WarpwaterError(f"color must be RGB in [0, 1], got {color!r}")
    if e.shape != (3,) or e.min() < 0.0:
        raise WarpwaterError(f"emissive_color must be RGB >= 0, got {emissive_color!r}")
    if prim_path is None:
        stem = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in os.path.splitext(os.path.basename(
            os.fspath(path)))[0]) or "Mesh"
        prim_path = f"/World/{'M' + stem if stem[0].isdigit() else stem}"
    return MeshData(path=prim_path, points=points, face_indices=faces, normals=None, uv=None, local_to_world=m,
                    color=tuple(float(v) for v in c), emissive_color=tuple(float(v) for v in e))
