"""Float a mesh file (OBJ / STL / GLB, read with trimesh) in a USD water scene and render it.

    python examples/render_mesh.py [MESH_FILE] [--scene usd_assets/pool_static.usda] [--out mesh.png]

Without MESH_FILE an icosphere is written to a temporary OBJ first. The mesh becomes a
``warpwater.io.MeshData`` in ``Scene.meshes`` (``mesh_data_from_file``: colour and a
local-to-world transform), so it is rendered with the scene's water, camera, sun and sky.
"""

import argparse
import logging
import os
import sys
import tempfile

import numpy as np
import warp as wp

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from warpwater.io.meshes import mesh_data_from_file  # noqa: E402
from warpwater.render import save_image  # noqa: E402
from warpwater.render.scene_adapter import SceneRenderer, load_render_scene  # noqa: E402

REPO = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mesh", nargs="?", default=None, help="mesh file (default: a generated icosphere)")
    ap.add_argument("--scene", default=os.path.join(REPO, "usd_assets", "pool_static.usda"))
    ap.add_argument("--out", default="mesh.png")
    ap.add_argument("--position", type=float, nargs=3, default=(0.0, -0.4, 0.5), metavar=("X", "Y", "Z"))
    ap.add_argument("--scale", type=float, default=0.8)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)
    wp.config.log_level = logging.WARNING
    path = args.mesh
    if path is None:
        import trimesh

        path = os.path.join(tempfile.mkdtemp(), "sphere.obj")
        trimesh.creation.icosphere(subdivisions=3, radius=1.0).export(path)
    m = np.diag([args.scale, args.scale, args.scale, 1.0])
    m[3, :3] = args.position  # row-vector convention: world = [p, 1] @ M
    scene, dome = load_render_scene(args.scene)
    scene.meshes.append(mesh_data_from_file(path, color=(0.85, 0.35, 0.15), local_to_world=m))
    renderer = SceneRenderer(scene, args.width, args.height, args.device, dome=dome, supersample=2)
    rgb, _ = renderer.render(0.0, buffers=False)
    print(f"wrote {save_image(args.out, rgb)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
