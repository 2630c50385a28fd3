#!/usr/bin/env python3
"""Builds scenes/wide-window/scene.gltf and scene.bin: scenes/sun-window
with a wider and taller window, and nothing else changed, so that more of
the sun's photons enter the room and more of them are seen: a scene whose
share of seen uniform photons lies between sun-window's and door-ajar's,
to place `--photon-sampler auto`'s line (README.md).

Every other dimension is sun-window's; make_reference.py renders this
module's scene with sun-window's make_reference.py. Run:
python3 make_scene.py"""
import importlib.util
import pathlib

here = pathlib.Path(__file__).parent
_spec = importlib.util.spec_from_file_location("sun_window_scene", here / "../sun-window/make_scene.py")
base = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(base)

# The window, an opening in the x = -X wall: z in [z0, z1], y in [y0, y1]
# (sun-window's is (0.4, 1.6, 1.0, 2.0), 1.2 m^2; this one 6.08 m^2).
base.WINDOW = WINDOW = (-1.0, 2.2, 0.4, 2.3)

# What make_reference.py reads, as sun-window's module has it.
X, H, Z, SIZE, SUN, MIRROR, CAMERA, MATERIALS = (
    base.X, base.H, base.Z, base.SIZE, base.SUN, base.MIRROR, base.CAMERA, base.MATERIALS)
sun, meshes = base.sun, base.meshes


def main():
    base.main(here, "wide-window")


if __name__ == "__main__":
    main()
