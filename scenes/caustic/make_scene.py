#!/usr/bin/env python3
"""Builds scenes/caustic/scene.gltf from the cornell-box's buffer (reused
as is: scene.bin is a copy): the same room, the big ceiling light replaced
by a small one (0.15 x 0.15 m at x = -0.5, the same power), the ceiling's
hole covered, one glass sphere (radius 0.3, floating 0.4 m above the floor)
whose caustic falls to its right, and a mirror panel low on the back wall
in which the caustic is seen again. Run: python3 make_scene.py"""
import json
import pathlib

here = pathlib.Path(__file__).parent
src = json.loads((here / "../cornell-box/scene.gltf").read_text())
mats = src["materials"]
white, red, green, light, mirror, glass = range(6)
small = json.loads(json.dumps(mats[light]))
small["name"] = "small_light"
# Same power as the cornell-box's 0.5 x 0.5 m light: radiance x (0.25 / 0.0225).
small["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = 17.0 * 0.25 / 0.0225
mats.append(small)
small_light = len(mats) - 1


def prim(pos, idx, mat):
    return {"attributes": {"POSITION": pos}, "indices": idx, "material": mat, "mode": 4}


doc = {
    "asset": {"version": "2.0", "generator": "scenes/caustic/make_scene.py"},
    "scene": 0,
    "scenes": [{"name": "caustic", "nodes": [0, 1, 2, 3, 4, 5], "extras": {"resolution": [256, 256]}}],
    "nodes": [
        {"name": "room", "mesh": 0},
        {"name": "small_light", "mesh": 1, "translation": [-0.5, -0.001, 0.0], "scale": [0.3, 1.0, 0.3]},
        {"name": "hole_cover", "mesh": 2, "translation": [0.0, 0.0005, 0.0]},
        {"name": "glass_sphere", "mesh": 3, "translation": [0.0, 0.7, 0.0], "scale": [0.3, 0.3, 0.3]},
        {"name": "mirror_panel", "mesh": 4, "translation": [0.0, 0.0, 0.002], "scale": [0.8, 0.4, 1.0]},
        {"name": "camera_rig", "translation": [0.0, 1.0, 0.0], "children": [6]},
        {"name": "camera", "camera": 0, "translation": [0.0, 0.0, 3.85]},
    ],
    "meshes": [
        {"name": "room", "primitives": [prim(0, 1, white), prim(2, 3, white), prim(4, 5, white), prim(6, 7, red), prim(8, 9, green)]},
        {"name": "small_light", "primitives": [prim(10, 11, small_light)]},
        {"name": "hole_cover", "primitives": [prim(10, 11, white)]},
        {"name": "glass_sphere", "primitives": [prim(12, 13, glass)]},
        {"name": "mirror_panel", "primitives": [prim(4, 5, mirror)]},
    ],
    "cameras": src["cameras"],
    "materials": mats,
    "accessors": src["accessors"],
    "bufferViews": src["bufferViews"],
    "buffers": src["buffers"],
    "extensionsUsed": src["extensionsUsed"],
}
(here / "scene.gltf").write_text(json.dumps(doc, indent=1) + "\n")
