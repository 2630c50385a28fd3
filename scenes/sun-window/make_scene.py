#!/usr/bin/env python3
"""Builds scenes/sun-window/scene.gltf and scene.bin: a closed room lit only
by a directional (sun) light through an open window in one wall. The sun
falls on a mirror tile on the floor, which throws it onto the ceiling as a
sharp caustic; the camera looks up at the ceiling and the far walls and
sees neither the window's sunlit floor patch nor the mirror, so everything
it sees is lit by light that came in through the window and bounced, and
nearly every photon from the sun's disk lands on the outside of the room
(README.md).

Every dimension is defined here once; make_reference.py imports this file
to build the same scene for Mitsuba 3. Run: python3 make_scene.py"""
import importlib.util
import math
import pathlib

here = pathlib.Path(__file__).parent
_spec = importlib.util.spec_from_file_location("two_rooms_scene", here / "../two-rooms/make_scene.py")
rooms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rooms)

SIZE = (256, 192)
# The room: x in [-X, X], y in [0, H], z in [-Z, Z]; its walls have no
# thickness and face in (one-sided: the outside is their black back).
X, H, Z = 2.0, 2.5, 2.5
# The window, an opening in the x = -X wall: z in [z0, z1], y in [y0, y1].
WINDOW = (0.4, 1.6, 1.0, 2.0)
# The sun: the direction its light travels (normalised in sun()), and its
# irradiance on a surface facing it (W/m^2).
SUN = {"direction": (0.5, -0.8, -0.35), "irradiance": 20.0}
# The mirror tile on the floor, in the window's sunlit patch: centre x, z,
# half size, 2 mm above the floor.
MIRROR = {"centre": (-1.06, 0.34), "half": 0.25, "lift": 0.002}
CAMERA = {"origin": (1.6, 1.2, 2.3), "target": (-1.2, 2.2, -1.2), "yfov": 0.95}
MATERIALS = {
    "wall": (0.7, 0.7, 0.7),
    "floor": (0.55, 0.42, 0.3),
    "mirror": (0.95, 0.95, 0.95),
}


def sun():
    """The sun's unit direction of travel."""
    d = SUN["direction"]
    n = math.sqrt(sum(c * c for c in d))
    return tuple(c / n for c in d)


def meshes():
    """(name, material, triangles) of the scene, in world space."""
    box = rooms.box((-X, 0, -Z), (X, H, Z), True, skip=("-x", "-y"))
    floor = rooms.box((-X, 0, -Z), (X, H, Z), True, skip=("-x", "+x", "+y", "-z", "+z"))
    # The window wall, facing +x (into the room), as four quads around
    # the opening.
    z0, z1, y0, y1 = WINDOW
    x = -X

    def wall_quad(za, zb, ya, yb):
        # Counter-clockwise seen from +x: (z, y) -> (x, y, z).
        return rooms.quad((x, ya, zb), (x, ya, za), (x, yb, za), (x, yb, zb))

    window_wall = (wall_quad(-Z, z0, 0, H) + wall_quad(z1, Z, 0, H)
                   + wall_quad(z0, z1, 0, y0) + wall_quad(z0, z1, y1, H))
    cx, cz = MIRROR["centre"]
    h, y = MIRROR["half"], MIRROR["lift"]
    mirror = rooms.quad((cx - h, y, cz - h), (cx - h, y, cz + h), (cx + h, y, cz + h), (cx + h, y, cz - h))
    return [("walls", "wall", box + window_wall), ("floor", "floor", floor), ("mirror", "mirror", mirror)]


def material(name, rgb):
    if name == "mirror":
        return {"name": name, "doubleSided": False,
                "pbrMetallicRoughness": {"baseColorFactor": [*rgb, 1.0], "metallicFactor": 1.0,
                                         "roughnessFactor": 0.0}}
    return rooms.material(name, rgb)


def sun_rotation():
    """The rotation (x, y, z, w) taking a glTF light's -Z to the sun's
    direction of travel (the look-at of rooms, from 0 towards it)."""
    return rooms.look_at_quaternion((0.0, 0.0, 0.0), sun())


def main(out=here, name="sun-window"):
    """Writes the scene as `out`/scene.gltf, named `name` (a variant's
    make_scene.py changes this module's settings and calls it)."""
    ms = meshes()
    names = list(MATERIALS)
    blob, views, accs, prims = rooms.buffers(ms, names)
    n = len(prims)
    doc = {
        "asset": {"version": "2.0", "generator": f"scenes/{name}/make_scene.py"},
        "scene": 0,
        "scenes": [{"name": name, "nodes": list(range(n + 2)),
                    "extras": {"resolution": list(SIZE)}}],
        "nodes": [{"name": m["name"], "mesh": i} for i, m in enumerate(prims)] + [
            {"name": "camera", "camera": 0, "translation": list(CAMERA["origin"]),
             "rotation": rooms.look_at_quaternion(CAMERA["origin"], CAMERA["target"])},
            {"name": "sun", "rotation": sun_rotation(),
             "extensions": {"KHR_lights_punctual": {"light": 0}}}],
        "meshes": prims,
        "cameras": [{"name": "camera", "type": "perspective",
                     "perspective": {"yfov": CAMERA["yfov"], "aspectRatio": SIZE[0] / SIZE[1], "znear": 0.001}}],
        "materials": [material(m, MATERIALS[m]) for m in names],
        "accessors": accs,
        "bufferViews": views,
        "buffers": [{"uri": "scene.bin", "byteLength": len(blob)}],
        "extensions": {"KHR_lights_punctual": {"lights": [
            {"name": "sun", "type": "directional", "color": [1.0, 1.0, 1.0], "intensity": SUN["irradiance"]}]}},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_specular"],
    }
    rooms.save(out, doc, blob, ms)


if __name__ == "__main__":
    main()
