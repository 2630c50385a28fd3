#!/usr/bin/env python3
"""Renders scenes/two-rooms/reference.exr with Mitsuba 3 (3.9.1,
scalar_rgb), an independent renderer, from the meshes and parameters of
make_scene.py, and writes beside it reference.variance.exr, the variance
of the mean from the passes' spread. It also prints the noise as
RMSE(mean of the even passes, mean of the odd ones) / 2, per pixel and for
8 x 8-block means.

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba==3.9.1 numpy
    /tmp/mi/bin/python make_reference.py PASSES SPP [VARIANT]

VARIANT is Mitsuba's (default scalar_rgb; llvm_ad_rgb is some 2.4x faster
here and needs libLLVM 15 or newer: Debian's libllvm19, with
DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so).
scenes/door-ajar/make_reference.py calls main() with its own meshes.
"""
import math
import pathlib
import sys
import tempfile

import importlib.util

import mitsuba as mi
import numpy as np


def sibling(name, path):
    """A script beside this one as a module of its own name (the door-ajar
    scripts load these by path, beside their own make_scene)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


s = sibling("two_rooms_scene", pathlib.Path(__file__).parent / "make_scene.py")

here = pathlib.Path(__file__).parent


def ply(path, tris):
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\n")
        f.write(f"element vertex {3 * len(tris)}\nproperty float x\nproperty float y\nproperty float z\n")
        f.write(f"element face {len(tris)}\nproperty list uchar int vertex_indices\nend_header\n")
        for t in tris:
            for p in t:
                f.write(" ".join(map(str, p)) + "\n")
        for i in range(len(tris)):
            f.write(f"3 {3 * i} {3 * i + 1} {3 * i + 2}\n")


def sensor(camera, size):
    """The perspective sensor of a scene's CAMERA (origin, target, yfov)
    at SIZE, with a box filter and independent samples."""
    w, h = size
    return {"type": "perspective", "fov_axis": "y", "fov": math.degrees(camera["yfov"]),
            "to_world": mi.ScalarTransform4f().look_at(
                origin=camera["origin"], target=camera["target"], up=(0, 1, 0)),
            "film": {"type": "hdrfilm", "width": w, "height": h,
                     "rfilter": {"type": "box"}, "pixel_format": "rgb"},
            "sampler": {"type": "independent", "sample_count": 1}}


def scene(tmp, meshes):
    d = {"type": "scene",
         "integrator": {"type": "path", "max_depth": -1, "rr_depth": 5, "hide_emitters": False},
         "sensor": sensor(s.CAMERA, s.SIZE)}
    for name, mat, tris in meshes:
        path = f"{tmp}/{name}.ply"
        ply(path, tris)
        # Mitsuba's diffuse is one-sided, black on the back, as the
        # glTF materials here (doubleSided false); the light emits from
        # its front only, as glTF's.
        shape = {"type": "ply", "filename": path, "face_normals": True,
                 "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": s.MATERIALS[mat]}}}
        if mat == "light":
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": (s.LIGHT["radiance"],) * 3}}
        d[name] = shape
    return mi.load_dict(d)


def main(out=here, meshes=None):
    passes, spp = int(sys.argv[1]), int(sys.argv[2])
    mi.set_variant(sys.argv[3] if len(sys.argv) > 3 else "scalar_rgb")
    with tempfile.TemporaryDirectory() as tmp:
        sc = scene(tmp, meshes if meshes is not None else s.meshes())
        imgs = []
        for k in range(passes):
            imgs.append(np.array(mi.render(sc, spp=spp, seed=k), dtype=np.float64))
            print(f"pass {k + 1} of {passes} done", flush=True)
    write(out, np.stack(imgs))


def write(out, stack):
    """`out`/reference.exr, the mean of the passes `stack`, and
    reference.variance.exr, that mean's variance from their spread; prints
    the mean and the noise of independent halves."""
    passes = len(stack)
    mean = stack.mean(axis=0)
    var = stack.var(axis=0, ddof=1) / passes
    mi.Bitmap(mean.astype(np.float32)).write(str(out / "reference.exr"))
    mi.Bitmap(var.astype(np.float32)).write(str(out / "reference.variance.exr"))
    a, b = stack[0::2].mean(axis=0), stack[1::2].mean(axis=0)
    h, w, _ = mean.shape
    blocks = lambda x: x.reshape(h // 8, 8, w // 8, 8, 3).mean(axis=(1, 3))
    print("mean RGB", mean.reshape(-1, 3).mean(axis=0))
    print(f"noise, RMSE(halves) / 2: per pixel {np.sqrt(((a - b) ** 2).mean()) / 2:.6f},"
          f" 8x8 blocks {np.sqrt(((blocks(a) - blocks(b)) ** 2).mean()) / 2:.6f}")


if __name__ == "__main__":
    main()
