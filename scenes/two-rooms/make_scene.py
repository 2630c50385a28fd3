#!/usr/bin/env python3
"""Builds scenes/two-rooms/scene.gltf and scene.bin: Veach's door setting.
Two rooms under one roof, joined by an open door in the wall between them;
the only light is on the far room's ceiling, the camera stands in the near
room, so most photons land where the camera does not look (README.md).

Every dimension is defined here once; make_reference.py imports this file
to build the same scene for Mitsuba 3. Run: python3 make_scene.py"""
import json
import math
import pathlib
import struct

here = pathlib.Path(__file__).parent

SIZE = (256, 192)
# The house: x in [-2, 2], y in [0, 2.5]; the far room z in [-4, -0.1],
# the wall z in [-0.1, 0.1], the near room z in [0.1, 4].
X, H, Z0, Z1, T = 2.0, 2.5, -4.0, 4.0, 0.1
# The door, in the wall: x in [0.5, 1.3], y in [0, 2].
DOOR = (0.5, 1.3, 2.0)
# The light: a square on the far room's ceiling, facing down.
LIGHT = {"centre": (-0.8, -2.6), "half": 0.3, "radiance": 60.0}
# A crate in the near room: centre x, z and half size; it stands on the floor.
CRATE = {"centre": (-0.7, 1.7), "half": 0.35}
CAMERA = {"origin": (-1.5, 1.5, 3.7), "target": (0.6, 0.9, 0.0), "yfov": 0.9}
MATERIALS = {
    "wall": (0.7, 0.7, 0.7),
    "floor": (0.55, 0.42, 0.3),
    "crate": (0.6, 0.25, 0.15),
    "light": (0.0, 0.0, 0.0),
    "door": (0.5, 0.45, 0.4),
}


def quad(a, b, c, d):
    """Two triangles whose front (counter-clockwise as seen) faces where
    (b - a) x (d - a) points."""
    return [(a, b, c), (a, c, d)]


def box(lo, hi, inward, skip=()):
    """The faces of an axis-aligned box, facing in or out; skip names the
    faces left out ("-x", "+y", ...), those that touch another surface."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    faces = {
        "-x": [(x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0)],
        "+x": [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)],
        "-y": [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)],
        "+y": [(x0, y1, z0), (x0, y1, z1), (x1, y1, z1), (x1, y1, z0)],
        "-z": [(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)],
        "+z": [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)],
    }
    out = []
    for name, (a, b, c, d) in faces.items():
        if name in skip:
            continue
        out += quad(a, d, c, b) if inward else quad(a, b, c, d)
    return out


def rotated_box(hinge, angle, size):
    """The faces of a door panel hinged at `hinge` on its near side's left
    edge: `size` (width, height, thickness) along x, y and -z when closed,
    swung by `angle` (radians) about the vertical hinge, its free edge
    towards -z; its bottom face (on the floor) left out."""
    w, h, t = size
    c, s = math.cos(angle), math.sin(angle)
    # Local (a, y, b): a along the panel, b along its near face's normal.
    def world(p):
        a, y, b = p
        return (hinge[0] + a * c + b * s, y, hinge[2] - a * s + b * c)
    return [tuple(world(p) for p in tri) for tri in box((0, 0, -t), (w, h, 0), False, skip=("-y",))]


def meshes(ajar=None):
    """(name, material, triangles) of the scene, in world space; with
    `ajar` (radians) a door panel in the doorway, swung that far open into
    the far room."""
    # The shell: one box facing in, its floor apart (another colour).
    shell = [t for t in box((-X, 0, Z0), (X, H, Z1), True, skip=("-y",))]
    floor = box((-X, 0, Z0), (X, H, Z1), True, skip=("-x", "+x", "+y", "-z", "+z"))
    # The wall between the rooms, as three solid blocks around the door;
    # faces that touch the shell are left out.
    d0, d1, dh = DOOR
    wall = box((-X, 0, -T), (d0, H, T), False, skip=("-x", "-y", "+y"))
    wall += box((d1, 0, -T), (X, H, T), False, skip=("+x", "-y", "+y"))
    wall += box((d0, dh, -T), (d1, H, T), False, skip=("-x", "+x", "+y"))
    cx, cz = CRATE["centre"]
    h = CRATE["half"]
    crate = box((cx - h, 0, cz - h), (cx + h, 2 * h, cz + h), False, skip=("-y",))
    lx, lz = LIGHT["centre"]
    s = LIGHT["half"]
    y = H - 0.001
    light = quad((lx - s, y, lz - s), (lx + s, y, lz - s), (lx + s, y, lz + s), (lx - s, y, lz + s))
    out = [("walls", "wall", shell + wall), ("floor", "floor", floor), ("crate", "crate", crate),
           ("light", "light", light)]
    if ajar is not None:
        # 1 cm short of the lintel, so that its top is not flush with it.
        out.append(("door", "door", rotated_box((d0, 0, -T), ajar, (d1 - d0, dh - 0.01, 0.04))))
    return out


def normal(t):
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = t
    u, v = (bx - ax, by - ay, bz - az), (cx - ax, cy - ay, cz - az)
    n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    return tuple(c / math.sqrt(sum(x * x for x in n)) for c in n)


def look_at_quaternion(origin, target):
    """The rotation (x, y, z, w) taking a glTF camera's -Z to the view
    direction and its +Y to the world's up as near as it can."""
    f = [t - o for t, o in zip(target, origin)]
    n = math.sqrt(sum(c * c for c in f))
    f = [c / n for c in f]
    r = [-f[2], 0.0, f[0]]  # f x (0, 1, 0)
    n = math.sqrt(sum(c * c for c in r))
    r = [c / n for c in r]
    u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]]
    # Columns of the rotation: r, u, -f.
    m = [[r[0], u[0], -f[0]], [r[1], u[1], -f[1]], [r[2], u[2], -f[2]]]
    w = math.sqrt(max(0.0, 1 + m[0][0] + m[1][1] + m[2][2])) / 2
    return [(m[2][1] - m[1][2]) / (4 * w), (m[0][2] - m[2][0]) / (4 * w), (m[1][0] - m[0][1]) / (4 * w), w]


def material(name, rgb):
    m = {"name": name, "doubleSided": False,
         "pbrMetallicRoughness": {"baseColorFactor": [*rgb, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
         "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}}
    if name == "light":
        m["emissiveFactor"] = [1.0, 1.0, 1.0]
        m["extensions"]["KHR_materials_emissive_strength"] = {"emissiveStrength": LIGHT["radiance"]}
    return m


def buffers(ms, names):
    """The buffer, buffer views, accessors and glTF meshes of `ms`
    ((name, material, triangles), flat-shaded, one primitive each), with
    each material's index in `names`."""
    blob, views, accs, prims = b"", [], [], []
    for mesh, mat, tris in ms:
        verts = [p for t in tris for p in t]
        pos = b"".join(struct.pack("<3f", *p) for p in verts)
        nor = b"".join(struct.pack("<3f", *normal(t)) * 3 for t in tris)
        idx = b"".join(struct.pack("<I", i) for i in range(len(verts)))
        attrs = {}
        for kind, data in (("POSITION", pos), ("NORMAL", nor), ("indices", idx)):
            views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data),
                          "target": 34963 if kind == "indices" else 34962})
            blob += data
            a = {"bufferView": len(views) - 1, "count": len(verts)}
            if kind == "indices":
                a.update(componentType=5125, type="SCALAR")
            else:
                a.update(componentType=5126, type="VEC3")
            if kind == "POSITION":
                a["min"] = [min(p[i] for p in verts) for i in range(3)]
                a["max"] = [max(p[i] for p in verts) for i in range(3)]
            accs.append(a)
            attrs[kind] = len(accs) - 1
        idx_acc = attrs.pop("indices")
        prims.append({"name": mesh, "primitives": [
            {"attributes": attrs, "indices": idx_acc, "material": names.index(mat), "mode": 4}]})
    return blob, views, accs, prims


def main(out=here, name="two-rooms", ajar=None):
    """Writes `out`/scene.gltf and scene.bin."""
    ms = meshes(ajar)
    names = [m for m in MATERIALS if any(m == mat for _, mat, _ in ms)]
    blob, views, accs, prims = buffers(ms, names)
    doc = {
        "asset": {"version": "2.0", "generator": f"scenes/{name}/make_scene.py"},
        "scene": 0,
        "scenes": [{"name": name, "nodes": list(range(len(prims) + 1)),
                    "extras": {"resolution": list(SIZE)}}],
        "nodes": [{"name": m["name"], "mesh": i} for i, m in enumerate(prims)] + [
            {"name": "camera", "camera": 0, "translation": list(CAMERA["origin"]),
             "rotation": look_at_quaternion(CAMERA["origin"], CAMERA["target"])}],
        "meshes": prims,
        "cameras": [{"name": "camera", "type": "perspective",
                     "perspective": {"yfov": CAMERA["yfov"], "aspectRatio": SIZE[0] / SIZE[1], "znear": 0.001}}],
        "materials": [material(n, MATERIALS[n]) for n in names],
        "accessors": accs,
        "bufferViews": views,
        "buffers": [{"uri": "scene.bin", "byteLength": len(blob)}],
        "extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_specular"],
    }
    save(out, doc, blob, ms)


def save(out, doc, blob, ms):
    """Writes `doc` as `out`/scene.gltf and `blob` as scene.bin, and says
    how many triangles of `ms` they hold."""
    (out / "scene.bin").write_bytes(blob)
    (out / "scene.gltf").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"{sum(len(t) for _, _, t in ms)} triangles, {len(blob)} bytes of buffer")


if __name__ == "__main__":
    main()
