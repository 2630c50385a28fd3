#!/usr/bin/env python3
"""Renders scenes/door-ajar/reference.exr and reference.variance.exr with
Mitsuba 3 (3.9.1), as scenes/two-rooms/make_reference.py does (the same
mapping and settings), with this scene's meshes.

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba==3.9.1 numpy
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \
        /tmp/mi/bin/python make_reference.py 80 256 llvm_ad_rgb
"""
import importlib.util
import pathlib

here = pathlib.Path(__file__).parent


def load(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


if __name__ == "__main__":
    ref = load("two_rooms_reference", here / "../two-rooms/make_reference.py")
    ajar = load("door_ajar_scene", here / "make_scene.py")
    ref.main(here, ajar.meshes())
