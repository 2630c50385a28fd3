#!/usr/bin/env python3
"""Builds scenes/glossy-spheres/scene.gltf and scene.bin: three rough metal
spheres on a grey floor under a square light, for checking the glTF
metallic-roughness BRDF against Mitsuba 3 (make_reference.py). Everything
the two renderers need is defined here once (the parameters below and the
meshes), and make_reference.py imports it. Run: python3 make_scene.py"""
import json
import math
import pathlib
import struct

here = pathlib.Path(__file__).parent

# The floor y = 0, 8 x 8 m, Lambertian (pure diffuse: metallic 0,
# KHR_materials_specular 0).
FLOOR = {"half": 4.0, "albedo": (0.5, 0.5, 0.5)}
# The light: a 1.5 x 1.5 m square at height 2.5 facing down, radiance 6.
LIGHT = {"half": 0.75, "y": 2.5, "radiance": 6.0}
# The spheres (radius 0.4, resting on the floor), metals of three
# roughnesses: (centre x, base colour, roughness).
RADIUS = 0.4
SPHERES = [
    (-1.0, (1.0, 0.78, 0.34), 0.2),
    (0.0, (0.95, 0.64, 0.54), 0.4),
    (1.0, (0.9, 0.9, 0.9), 0.6),
]
# The camera: at ORIGIN looking at TARGET, yfov in radians.
ORIGIN = (0.0, 1.0, 3.5)
TARGET = (0.0, 0.4, 0.0)
YFOV = 0.6
SIZE = (128, 96)


def icosphere(levels):
    """Unit icosphere: vertices (unit vectors, also the normals) and
    counter-clockwise faces seen from outside."""
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    v = [tuple(c / math.sqrt(sum(x * x for x in p)) for c in p) for p in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(levels):
        mid = {}

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                p = [(v[a][i] + v[b][i]) / 2 for i in range(3)]
                n = math.sqrt(sum(x * x for x in p))
                v.append(tuple(x / n for x in p))
                mid[k] = len(v) - 1
            return mid[k]

        f = [g for a, b, c in f for g in
             ((a, m(a, b), m(c, a)), (b, m(b, c), m(a, b)), (c, m(c, a), m(b, c)),
              (m(a, b), m(b, c), m(c, a)))]
    return v, f


def meshes():
    """World-space meshes: (name, positions, normals or None, faces, material)."""
    h = FLOOR["half"]
    floor = [(-h, 0, h), (h, 0, h), (h, 0, -h), (-h, 0, -h)]
    l, y = LIGHT["half"], LIGHT["y"]
    # Counter-clockwise seen from below: facing down.
    light = [(-l, y, -l), (l, y, -l), (l, y, l), (-l, y, l)]
    out = [("floor", floor, None, [(0, 1, 2), (0, 2, 3)], "floor"),
           ("light", light, None, [(0, 1, 2), (0, 2, 3)], "light")]
    v, f = icosphere(3)
    for i, (x, _, _) in enumerate(SPHERES):
        pos = [(x + RADIUS * p[0], RADIUS + RADIUS * p[1], RADIUS * p[2]) for p in v]
        out.append((f"sphere{i}", pos, v, f, f"metal{i}"))
    return out


def camera_quaternion():
    """The rotation about x that turns the glTF camera's -z towards TARGET."""
    d = [TARGET[i] - ORIGIN[i] for i in range(3)]
    phi = math.atan2(d[1], -d[2])
    return (math.sin(phi / 2), 0.0, 0.0, math.cos(phi / 2))


def write_gltf():
    blob = bytearray()
    views, accessors = [], []

    def add(data, fmt, count, kind, component, target, bounds=None):
        while len(blob) % 4:
            blob.append(0)
        off = len(blob)
        for item in data:
            blob.extend(struct.pack(fmt, *item))
        views.append({"buffer": 0, "byteOffset": off, "byteLength": len(blob) - off, "target": target})
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": count, "type": kind}
        if bounds:
            acc["min"], acc["max"] = bounds
        accessors.append(acc)
        return len(accessors) - 1

    materials = {
        "floor": {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [*FLOOR["albedo"], 1.0], "metallicFactor": 0.0},
                  "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}},
        "light": {"name": "light", "pbrMetallicRoughness": {"baseColorFactor": [0, 0, 0, 1], "metallicFactor": 0.0},
                  "emissiveFactor": [1.0, 1.0, 1.0],
                  "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": LIGHT["radiance"]},
                                 "KHR_materials_specular": {"specularFactor": 0.0}}},
    }
    for i, (_, base, rough) in enumerate(SPHERES):
        materials[f"metal{i}"] = {"name": f"metal{i}", "pbrMetallicRoughness": {
            "baseColorFactor": [*base, 1.0], "metallicFactor": 1.0, "roughnessFactor": rough}}
    names = list(materials)
    gl_meshes, nodes = [], []
    for name, pos, nor, faces, mat in meshes():
        lo = [min(p[k] for p in pos) for k in range(3)]
        hi = [max(p[k] for p in pos) for k in range(3)]
        attrs = {"POSITION": add(pos, "<3f", len(pos), "VEC3", 5126, 34962, (lo, hi))}
        if nor:
            attrs["NORMAL"] = add(nor, "<3f", len(nor), "VEC3", 5126, 34962)
        idx = add([(i,) for face in faces for i in face], "<I", 3 * len(faces), "SCALAR", 5125, 34963)
        gl_meshes.append({"name": name, "primitives": [{"attributes": attrs, "indices": idx, "material": names.index(mat)}]})
        nodes.append({"name": name, "mesh": len(gl_meshes) - 1})
    nodes.append({"name": "camera", "camera": 0, "translation": list(ORIGIN), "rotation": list(camera_quaternion())})
    doc = {
        "asset": {"version": "2.0", "generator": "scenes/glossy-spheres/make_scene.py"},
        "extensionsUsed": ["KHR_materials_specular", "KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": gl_meshes,
        "materials": [materials[n] for n in names],
        "cameras": [{"type": "perspective", "perspective": {"yfov": YFOV, "znear": 0.01, "aspectRatio": SIZE[0] / SIZE[1]}}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob), "uri": "scene.bin"}],
    }
    (here / "scene.bin").write_bytes(bytes(blob))
    (here / "scene.gltf").write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    write_gltf()
