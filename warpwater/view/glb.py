"""A minimal binary glTF 2.0 (GLB) writer for one triangle mesh with per-vertex normals and
colours: the form in which viser sends a mesh with vertex colours to three.js.

Layout (glTF 2.0 spec, "GLB File Format"): a 12-byte header (magic ``glTF``, version 2, total
length), a JSON chunk (padded with spaces to 4 bytes) and a BIN chunk (padded with zeros).
Accessors: POSITION (float32 VEC3, with min/max as the spec requires), NORMAL (float32 VEC3),
COLOR_0 (normalised uint8 VEC4, linear RGB) and the indices (uint32 SCALAR). Byte packing only.
"""

from __future__ import annotations

import json
import struct

import numpy as np

FLOAT, UBYTE, UINT = 5126, 5121, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


class GlbMesh:
    """Encodes frames of one mesh whose faces stay fixed (the index bytes are packed once).

    Args:
        faces: (F, 3) triangle vertex indices.
        roughness, metallic: the glTF metallic-roughness material (base colour white: the vertex
            colours give it).
        double_sided: draw back faces too.
    """

    def __init__(self, faces, roughness: float = 0.3, metallic: float = 0.0, double_sided: bool = True):
        self.faces = np.ascontiguousarray(np.asarray(faces).reshape(-1, 3), dtype=np.uint32)
        self.index_bytes = self.faces.tobytes()
        self.material = {"pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                                                  "metallicFactor": float(metallic),
                                                  "roughnessFactor": float(roughness)},
                         "doubleSided": bool(double_sided)}

    def _layout(self, n: int, normals: bool, colors: bool):
        """The BIN chunk (a bytearray with the indices in place) and the buffer views and accessors
        (POSITION's min/max left to fill) for ``n`` vertices: built once per layout."""
        key = (n, normals, colors)
        if getattr(self, "_key", None) == key:
            return self._bin, self._doc, self._slots
        parts = [("POSITION", 12 * n, ARRAY_BUFFER, {"componentType": FLOAT, "count": n, "type": "VEC3"})]
        if normals:
            parts.append(("NORMAL", 12 * n, ARRAY_BUFFER, {"componentType": FLOAT, "count": n, "type": "VEC3"}))
        if colors:
            parts.append(("COLOR_0", 4 * n, ARRAY_BUFFER,
                          {"componentType": UBYTE, "normalized": True, "count": n, "type": "VEC4"}))
        parts.append(("indices", len(self.index_bytes), ELEMENT_ARRAY_BUFFER,
                      {"componentType": UINT, "count": int(self.faces.size), "type": "SCALAR"}))
        views, accessors, slots, offset = [], [], {}, 0
        for name, size, target, acc in parts:
            views.append({"buffer": 0, "byteOffset": offset, "byteLength": size, "target": target})
            accessors.append(dict(acc, bufferView=len(views) - 1))
            slots[name] = (len(accessors) - 1, offset, size)
            offset += size + (-size % 4)
        binary = bytearray(offset)
        _, off, size = slots["indices"]
        binary[off:off + size] = self.index_bytes
        attributes = {k: v[0] for k, v in slots.items() if k != "indices"}
        doc = {"asset": {"version": "2.0", "generator": "warpwater"}, "scene": 0, "scenes": [{"nodes": [0]}],
               "nodes": [{"mesh": 0}],
               "meshes": [{"primitives": [{"attributes": attributes, "indices": slots["indices"][0], "material": 0,
                                           "mode": 4}]}],
               "materials": [self.material], "buffers": [{"byteLength": offset}], "bufferViews": views,
               "accessors": accessors}
        self._key, self._bin, self._doc, self._slots = key, binary, doc, slots
        return binary, doc, slots

    def encode(self, points: np.ndarray, normals: np.ndarray | None, colors: np.ndarray | None,
               bounds=None) -> bytes:
        """GLB bytes of the mesh with (V, 3) float32 ``points``, optional (V, 3) float32
        ``normals`` and optional (V, 4) uint8 ``colors`` (each copied once into the BIN chunk);
        ``bounds``: the points' (min, max) when known (else computed here)."""
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        n = points.shape[0]
        binary, doc, slots = self._layout(n, normals is not None, colors is not None)
        for name, data, dtype in (("POSITION", points, np.float32), ("NORMAL", normals, np.float32),
                                  ("COLOR_0", colors, np.uint8)):
            if data is not None:
                _, off, size = slots[name]
                np.frombuffer(binary, dtype=dtype, count=size // np.dtype(dtype).itemsize, offset=off)[:] = \
                    np.asarray(data, dtype=dtype).reshape(-1)
        acc = doc["accessors"][slots["POSITION"][0]]
        if bounds is not None:
            lo, hi = bounds
        else:
            lo, hi = (points.min(axis=0), points.max(axis=0)) if n else (np.zeros(3), np.zeros(3))
        acc["min"], acc["max"] = [float(v) for v in lo], [float(v) for v in hi]
        js = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
        total = 12 + 8 + len(js) + 8 + len(binary)
        return b"".join([struct.pack("<4sII", b"glTF", 2, total), struct.pack("<I4s", len(js), b"JSON"), js,
                         struct.pack("<I4s", len(binary), b"BIN\0"), binary])


def decode(glb: bytes) -> tuple[dict, bytes]:
    """(JSON document, BIN chunk) of GLB bytes (for tests and tools)."""
    magic, version, total = struct.unpack_from("<4sII", glb, 0)
    if magic != b"glTF" or version != 2 or total != len(glb):
        raise ValueError("not a glTF 2.0 binary")
    jlen, jtype = struct.unpack_from("<I4s", glb, 12)
    doc = json.loads(glb[20:20 + jlen])
    blen, btype = struct.unpack_from("<I4s", glb, 20 + jlen)
    if jtype != b"JSON" or btype != b"BIN\0":
        raise ValueError("GLB chunks out of order")
    return doc, glb[28 + jlen:28 + jlen + blen]


def accessor_array(doc: dict, binary: bytes, index: int) -> np.ndarray:
    """The numpy array of accessor ``index`` of a decoded GLB."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {FLOAT: np.float32, UBYTE: np.uint8, UINT: np.uint32}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc["type"]]
    data = np.frombuffer(binary, dtype=dtype, count=acc["count"] * width, offset=view["byteOffset"])
    return data.reshape(acc["count"], width) if width > 1 else data
