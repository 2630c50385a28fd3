#!/usr/bin/env python3
"""Builds scenes/door-ajar/scene.gltf and scene.bin: scenes/two-rooms
(whose make_scene.py defines everything) with a door panel in the
doorway, swung ANGLE degrees open into the far room, so the near room is
lit only through the gap at the door's free edge: Veach's door setting.
make_reference.py renders it with Mitsuba 3. Run: python3 make_scene.py"""
import importlib.util
import math
import pathlib

here = pathlib.Path(__file__).parent
_spec = importlib.util.spec_from_file_location("two_rooms_scene", here / "../two-rooms/make_scene.py")
rooms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rooms)

ANGLE = 20.0


def meshes():
    return rooms.meshes(math.radians(ANGLE))


if __name__ == "__main__":
    rooms.main(here, "door-ajar", math.radians(ANGLE))
