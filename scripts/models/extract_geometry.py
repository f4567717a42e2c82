#!/usr/bin/env python3
"""Extracts MediaPipe's canonical face mesh and the landmark region index sets.

- canonical_face_model.json / .obj: from `geometry_pipeline_metadata_landmarks.binarypb`, which
  lies inside `face_mesh_solution_packed_assets.data` of npm @mediapipe/face_mesh 0.4.1657299874
  at the byte range listed in `face_mesh_solution_packed_assets_loader.js`
  ([3737848, 3757224) for that version). The protobuf is MediaPipe's GeometryPipelineMetadata:
    1 canonical_mesh (Mesh3d {1 vertex_type, 2 primitive_type, 3 vertex_buffer (packed float:
      x, y, z, u, v per vertex), 4 index_buffer (packed uint32, triangles)}),
    2 procrustes_landmark_basis (repeated {1 landmark_id, 2 weight}), 3 input_source (enum).
  It is decoded here by hand (a dozen lines) so that no protobuf schema needs compiling.
- face_mesh_regions.json: the edge lists of mediapipe/python/solutions/face_mesh_connections.py
  (PyPI mediapipe 0.10.21), in source order (read with `ast`, not by importing: the module
  stores frozensets, whose order is arbitrary).

Only the standard library is used. usage: see scripts/models/make_models.sh
"""
import argparse
import ast
import json
import re
import struct
import sys

REGIONS = [
    "FACEMESH_LIPS",
    "FACEMESH_LEFT_EYE",
    "FACEMESH_LEFT_IRIS",
    "FACEMESH_LEFT_EYEBROW",
    "FACEMESH_RIGHT_EYE",
    "FACEMESH_RIGHT_EYEBROW",
    "FACEMESH_RIGHT_IRIS",
    "FACEMESH_FACE_OVAL",
    "FACEMESH_NOSE",
]
ASSET = "geometry_pipeline_metadata_landmarks.binarypb"


def varint(b, i):
    v = s = 0
    while True:
        c = b[i]
        i += 1
        v |= (c & 0x7F) << s
        s += 7
        if c < 0x80:
            return v, i


def fields(b):
    """(field number, wire type, value) of one protobuf message; value is bytes for type 2."""
    i = 0
    while i < len(b):
        key, i = varint(b, i)
        f, t = key >> 3, key & 7
        if t == 0:
            v, i = varint(b, i)
        elif t == 1:
            v, i = b[i : i + 8], i + 8
        elif t == 5:
            v, i = b[i : i + 4], i + 4
        elif t == 2:
            n, i = varint(b, i)
            v, i = b[i : i + n], i + n
        else:
            raise ValueError(f"unsupported wire type {t}")
        yield f, t, v


def packed_varints(b):
    out, i = [], 0
    while i < len(b):
        v, i = varint(b, i)
        out.append(v)
    return out


def asset_range(loader_js):
    text = open(loader_js).read()
    m = re.search(r'"filename":\s*"[^"]*/' + re.escape(ASSET) + r'",\s*"start":\s*(\d+),\s*"end":\s*(\d+)', text)
    if not m:
        sys.exit(f"{ASSET} not listed in {loader_js}")
    return int(m.group(1)), int(m.group(2))


def canonical_mesh(packed, loader_js):
    start, end = asset_range(loader_js)
    blob = open(packed, "rb").read()[start:end]
    basis, verts, idx = [], [], []
    for f, t, v in fields(blob):
        if f == 2 and t == 2:
            lid, w = 0, 0.0
            for g, u, x in fields(v):
                if g == 1:
                    lid = x
                elif g == 2:
                    w = struct.unpack("<f", x)[0]
            basis.append([lid, w])
        elif f == 1 and t == 2:
            for g, u, x in fields(v):
                if g == 3:
                    verts += struct.unpack(f"<{len(x) // 4}f", x) if u == 2 else [struct.unpack("<f", x)[0]]
                elif g == 4:
                    idx += packed_varints(x) if u == 2 else [x]
    if len(verts) % 5 or len(idx) % 3:
        sys.exit("unexpected canonical mesh layout")
    n = len(verts) // 5
    xyz = [list(verts[5 * k : 5 * k + 3]) for k in range(n)]
    uv = [list(verts[5 * k + 3 : 5 * k + 5]) for k in range(n)]
    tris = [idx[3 * k : 3 * k + 3] for k in range(len(idx) // 3)]
    return xyz, uv, tris, basis, (start, end)


def regions(connections_py):
    tree = ast.parse(open(connections_py).read())
    found = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            name = getattr(node.targets[0], "id", None)
            call = node.value
            if name in REGIONS and isinstance(call, ast.Call) and call.args:
                found[name] = [list(ast.literal_eval(e)) for e in call.args[0].elts]
    missing = [r for r in REGIONS if r not in found]
    if missing:
        sys.exit(f"not found in {connections_py}: {missing}")
    return {r: found[r] for r in REGIONS}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--packed", required=True)
    ap.add_argument("--loader", required=True)
    ap.add_argument("--connections", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    xyz, uv, tris, basis, (start, end) = canonical_mesh(a.packed, a.loader)
    doc = {"vertices_xyz": xyz, "uv": uv, "triangles": tris, "procrustes_landmark_basis": basis}
    with open(f"{a.out}/canonical_face_model.json", "w") as f:
        f.write(json.dumps(doc))
    with open(f"{a.out}/canonical_face_model.obj", "w") as f:
        f.write(f"# MediaPipe canonical face mesh, decoded from {ASSET}\n")
        f.write(f"# {len(xyz)} vertices (cm units, x right, y up, z toward viewer), {len(tris)} triangles\n")
        for p in xyz:
            f.write("v %.6f %.6f %.6f\n" % tuple(p))
        for t in uv:
            f.write("vt %.6f %.6f\n" % tuple(t))
        for t in tris:
            f.write("f " + " ".join(f"{i + 1}/{i + 1}" for i in t) + "\n")
    with open(f"{a.out}/face_mesh_regions.json", "w") as f:
        f.write(json.dumps(regions(a.connections)))
    print(f"bytes [{start}, {end}): {len(xyz)} vertices, {len(tris)} triangles, {len(basis)} basis landmarks",
          file=sys.stderr)


if __name__ == "__main__":
    main()
