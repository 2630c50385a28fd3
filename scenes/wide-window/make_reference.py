#!/usr/bin/env python3
"""Renders scenes/wide-window/reference.exr and reference.variance.exr with
Mitsuba 3 (3.9.1), an independent renderer: sun-window's make_reference.py
(Mitsuba's particle tracer, the sun as a `directionalarea` rectangle
across the beam) on this folder's scene, make_scene.py. Its set-up and
arguments are sun-window's (README.md): make_reference.py PASSES SPP."""
import importlib.util
import pathlib

here = pathlib.Path(__file__).parent
_spec = importlib.util.spec_from_file_location("sun_window_reference", here / "../sun-window/make_reference.py")
reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference)
# Its scene and its output folder are this folder's.
reference.s = reference.sibling("wide_window_scene", here / "make_scene.py")
reference.here = here

if __name__ == "__main__":
    reference.main()
