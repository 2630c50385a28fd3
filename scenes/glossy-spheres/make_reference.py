#!/usr/bin/env python3
"""Renders scenes/glossy-spheres/reference.exr with Mitsuba 3 (3.9.1,
scalar_rgb), an independent renderer, from the parameters and meshes of
make_scene.py, and writes beside it reference.variance.exr (the variance
of the mean, from the passes' spread) and reference.mask.exr (where a pixel
centre sees the floor, 1, or sphere i facing the camera with n . v >= 0.5,
2 + i; 0 elsewhere: see README.md for why the silhouettes are left out).

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba==3.9.1 numpy
    /tmp/mi/bin/python make_reference.py PASSES SPP
    /tmp/mi/bin/python make_reference.py --mask   # the mask alone
"""
import math
import pathlib
import sys
import tempfile

import mitsuba as mi
import numpy as np

import make_scene as s

mi.set_variant("scalar_rgb")
here = pathlib.Path(__file__).parent


def ply(path, pos, nor, faces):
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\n")
        f.write(f"element vertex {len(pos)}\nproperty float x\nproperty float y\nproperty float z\n")
        if nor:
            f.write("property float nx\nproperty float ny\nproperty float nz\n")
        f.write(f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
        for i, p in enumerate(pos):
            f.write(" ".join(map(str, p + (nor[i] if nor else ()))) + "\n")
        for a, b, c in faces:
            f.write(f"3 {a} {b} {c}\n")


def scene(tmp):
    d = {"type": "scene",
         "integrator": {"type": "path", "max_depth": -1, "rr_depth": 5, "hide_emitters": False},
         "sensor": {"type": "perspective", "fov_axis": "y", "fov": math.degrees(s.YFOV),
                    "to_world": mi.ScalarTransform4f().look_at(origin=s.ORIGIN, target=s.TARGET, up=(0, 1, 0)),
                    "film": {"type": "hdrfilm", "width": s.SIZE[0], "height": s.SIZE[1],
                             "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                    "sampler": {"type": "independent", "sample_count": 1}}}
    for name, pos, nor, faces, mat in s.meshes():
        path = f"{tmp}/{name}.ply"
        ply(path, pos, nor, faces)
        shape = {"type": "ply", "filename": path, "face_normals": nor is None}
        if mat == "floor":
            shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": s.FLOOR["albedo"]}}
        elif mat == "light":
            shape["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": (0, 0, 0)}}
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": (s.LIGHT["radiance"],) * 3}}
        else:
            _, base, rough = s.SPHERES[int(mat[-1])]
            # glTF's metal lobe: Schlick Fresnel from the base colour, GGX
            # with alpha = roughness^2 (principled squares it too).
            shape["bsdf"] = {"type": "principled", "base_color": {"type": "rgb", "value": base},
                             "metallic": 1.0, "roughness": rough, "specular": 0.5}
        d[name] = shape
    return mi.load_dict(d)


def mask():
    """Per pixel centre's ray: 1 on the floor, 2 + i on sphere i where
    n . v >= 0.5 (the spheres taken as exact), else 0."""
    w, h = s.SIZE
    o = np.array(s.ORIGIN)
    fwd = np.array(s.TARGET) - o
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, (0, 1, 0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    t = math.tan(s.YFOV / 2)
    out = np.zeros((h, w, 3), np.float32)
    for y in range(h):
        for x in range(w):
            u = (2 * (x + 0.5) / w - 1) * t * w / h
            v = (1 - 2 * (y + 0.5) / h) * t
            d = fwd + u * right + v * up
            d /= np.linalg.norm(d)
            best, keep = math.inf, 0.0
            for i, (cx, _, _) in enumerate(s.SPHERES):
                c = np.array((cx, s.RADIUS, 0.0))
                oc = o - c
                b = oc @ d
                disc = b * b - (oc @ oc - s.RADIUS ** 2)
                if disc > 0:
                    tt = -b - math.sqrt(disc)
                    if 0 < tt < best:
                        n = (o + tt * d - c) / s.RADIUS
                        best, keep = tt, (2.0 + i) * float(-(n @ d) >= 0.5)
            if d[1] < 0:
                tt = -o[1] / d[1]
                p = o + tt * d
                if tt < best and abs(p[0]) < s.FLOOR["half"] and abs(p[2]) < s.FLOOR["half"]:
                    best, keep = tt, 1.0
            out[y, x] = keep
    return out


def main():
    if sys.argv[1:] == ["--mask"]:
        mi.Bitmap(mask()).write(str(here / "reference.mask.exr"))
        return
    passes, spp = int(sys.argv[1]), int(sys.argv[2])
    with tempfile.TemporaryDirectory() as tmp:
        sc = scene(tmp)
        imgs = []
        for k in range(passes):
            imgs.append(np.array(mi.render(sc, spp=spp, seed=k), dtype=np.float64))
            print(f"pass {k + 1} of {passes} done", flush=True)
    stack = np.stack(imgs)
    mean = stack.mean(axis=0)
    var = stack.var(axis=0, ddof=1) / passes
    mi.Bitmap(mean.astype(np.float32)).write(str(here / "reference.exr"))
    mi.Bitmap(var.astype(np.float32)).write(str(here / "reference.variance.exr"))
    mi.Bitmap(mask()).write(str(here / "reference.mask.exr"))
    print("mean RGB", mean.reshape(-1, 3).mean(axis=0))


if __name__ == "__main__":
    main()
