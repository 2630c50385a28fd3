#!/usr/bin/env python3
"""Builds scenes/sharp-caustic/scene.gltf: the caustic scene's room and
mirror (from the cornell-box's buffer, copied into scene.bin with the new
geometry after it), a smaller light (0.05 x 0.05 m at x = -0.5, the
cornell-box light's power) and a faceted glass sphere: an icosphere of 320
flat faces (two subdivisions), radius 0.3, centre (0, 0.7, 0). Each facet
pair is a small prism, so the caustic on the floor is a pattern of sharp
images of the light, also seen in the mirror. Run: python3 make_scene.py"""
import json
import math
import pathlib
import struct

here = pathlib.Path(__file__).parent
caustic = json.loads((here / "../caustic/scene.gltf").read_text())
base = (here / "../cornell-box/scene.bin").read_bytes()


def icosphere(levels):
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


verts, faces = icosphere(2)
pos = b"".join(struct.pack("<3f", *p) for p in verts)
idx = b"".join(struct.pack("<3I", *t) for t in faces)
off = len(base) + (-len(base)) % 4
blob = base + b"\0" * (off - len(base)) + pos + idx
(here / "scene.bin").write_bytes(blob)

doc = json.loads(json.dumps(caustic))
doc["asset"]["generator"] = "scenes/sharp-caustic/make_scene.py"
doc["scenes"][0]["name"] = "sharp-caustic"
doc["buffers"] = [{"uri": "scene.bin", "byteLength": len(blob)}]
views, accs = doc["bufferViews"], doc["accessors"]
views.append({"buffer": 0, "byteOffset": off, "byteLength": len(pos), "target": 34962})
accs.append({"bufferView": len(views) - 1, "componentType": 5126, "count": len(verts), "type": "VEC3",
             "min": [min(p[i] for p in verts) for i in range(3)],
             "max": [max(p[i] for p in verts) for i in range(3)]})
views.append({"buffer": 0, "byteOffset": off + len(pos), "byteLength": len(idx), "target": 34963})
accs.append({"bufferView": len(views) - 1, "componentType": 5125, "count": 3 * len(faces), "type": "SCALAR"})
sphere = {"name": "faceted_glass_sphere",
          "primitives": [{"attributes": {"POSITION": len(accs) - 2}, "indices": len(accs) - 1,
                          "material": 5, "mode": 4}]}
meshes = doc["meshes"]
meshes[3] = sphere
# The light: 0.05 m a side (the caustic scene's is 0.15: scale 0.1 of a 0.5 m quad)
# with the cornell-box light's power, radiance 17 x 0.25 / 0.0025.
nodes = doc["nodes"]
light = next(n for n in nodes if n["name"] == "small_light")
light["scale"] = [0.1, 1.0, 0.1]
mat = next(m for m in doc["materials"] if m["name"] == "small_light")
mat["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = 17.0 * 0.25 / 0.0025
next(n for n in nodes if n["name"] == "glass_sphere")["name"] = "faceted_glass_sphere"
(here / "scene.gltf").write_text(json.dumps(doc, indent=1) + "\n")
print(f"{len(faces)} facets, {len(blob)} bytes of buffer")
