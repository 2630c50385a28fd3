#!/usr/bin/env python3
"""Writes scenes/cornell-box/reference.variance.exr: the per-pixel variance
of the reference's mean (8,448 samples a pixel, Mitsuba 3.9.1), estimated
with the same renderer and settings as the reference (README.md) from
PASSES independent passes of SPP samples (seeds 1000 and up, none of the
reference's 0 to 131): the variance of one sample is SPP times the
variance of a pass's mean, and the reference's is that over 8,448.

It reads scene.gltf itself (the subset this scene uses: meshes of
triangles under translated and scaled nodes; Lambert, mirror, glass and
emissive materials), so the variance is the reference's renderer's, not
ours. It also prints how far its own mean lies from reference.exr, in
units of the expected spread, as a check that the scene was rebuilt
faithfully.

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba==3.9.1 numpy
    /tmp/mi/bin/python make_variance.py 16 64
"""
import json
import math
import pathlib
import sys
import tempfile

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")
here = pathlib.Path(__file__).parent
REFERENCE_SPP = 8448


def accessor(g, data, k):
    a = g["accessors"][k]
    v = g["bufferViews"][a["bufferView"]]
    start = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}[a["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3}[a["type"]]
    n = a["count"] * width
    return np.frombuffer(data, dtype, n, start).reshape(a["count"], width)


def ply(path, pos, faces):
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\n")
        f.write(f"element vertex {len(pos)}\nproperty float x\nproperty float y\nproperty float z\n")
        f.write(f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
        for p in pos:
            f.write(f"{p[0]} {p[1]} {p[2]}\n")
        for a, b, c in faces:
            f.write(f"3 {a} {b} {c}\n")


def bsdf(m):
    pbr = m["pbrMetallicRoughness"]
    base = tuple(pbr["baseColorFactor"][:3])
    ext = m.get("extensions", {})
    if "KHR_materials_transmission" in ext:
        return {"type": "dielectric", "int_ior": ext["KHR_materials_ior"]["ior"], "ext_ior": 1.0}
    if pbr.get("metallicFactor", 1.0) == 1.0:
        return {"type": "conductor", "material": "none",
                "specular_reflectance": {"type": "rgb", "value": base}}
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": base}}


def scene(tmp, size):
    g = json.loads((here / "scene.gltf").read_text())
    data = (here / g["buffers"][0]["uri"]).read_bytes()
    cam_rig = g["nodes"][3]["translation"]
    cam = g["nodes"][4]["translation"]
    origin = [a + b for a, b in zip(cam_rig, cam)]
    yfov = g["cameras"][0]["perspective"]["yfov"]
    d = {"type": "scene",
         "integrator": {"type": "path", "max_depth": -1, "rr_depth": 5, "hide_emitters": False},
         "sensor": {"type": "perspective", "fov_axis": "y", "fov": math.degrees(yfov),
                    "to_world": mi.ScalarTransform4f().look_at(
                        origin=origin, target=[origin[0], origin[1], origin[2] - 1], up=(0, 1, 0)),
                    "film": {"type": "hdrfilm", "width": size, "height": size,
                             "rfilter": {"type": "box"}, "pixel_format": "rgb"},
                    "sampler": {"type": "independent", "sample_count": 1}}}
    for n, node in enumerate(g["nodes"]):
        if "mesh" not in node:
            continue
        t = np.array(node.get("translation", [0, 0, 0]), np.float64)
        s = np.array(node.get("scale", [1, 1, 1]), np.float64)
        assert "rotation" not in node and "children" not in node, "a node this script cannot place"
        for p, prim in enumerate(g["meshes"][node["mesh"]]["primitives"]):
            pos = accessor(g, data, prim["attributes"]["POSITION"]) * s + t
            faces = accessor(g, data, prim["indices"]).reshape(-1, 3)
            path = f"{tmp}/n{n}p{p}.ply"
            ply(path, pos, faces)
            m = g["materials"][prim["material"]]
            shape = {"type": "ply", "filename": path, "face_normals": True, "bsdf": bsdf(m)}
            if "emissiveFactor" in m:
                k = m["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"]
                le = tuple(k * c for c in m["emissiveFactor"])
                shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": le}}
            d[f"n{n}p{p}"] = shape
    return mi.load_dict(d)


def main():
    passes, spp = int(sys.argv[1]), int(sys.argv[2])
    reference = np.array(mi.Bitmap(str(here / "reference.exr")), dtype=np.float64)
    with tempfile.TemporaryDirectory() as tmp:
        sc = scene(tmp, reference.shape[0])
        imgs = []
        for k in range(passes):
            imgs.append(np.array(mi.render(sc, spp=spp, seed=1000 + k), dtype=np.float64))
            print(f"pass {k + 1} of {passes} done", flush=True)
    stack = np.stack(imgs)
    per_sample = stack.var(axis=0, ddof=1) * spp
    var = per_sample / REFERENCE_SPP
    mi.Bitmap(var.astype(np.float32)).write(str(here / "reference.variance.exr"))
    # The check: this mean against the reference, in units of both means'
    # spread, over the whole image and over 8 x 8 blocks.
    mean = stack.mean(axis=0)
    spread = per_sample / (passes * spp) + var
    z = np.where(spread > 0, (mean - reference) / np.sqrt(np.maximum(spread, 1e-30)), 0.0)
    h, w, _ = mean.shape
    blocks = lambda a: a.reshape(h // 8, 8, w // 8, 8, 3).mean(axis=(1, 3))
    zb = (blocks(mean) - blocks(reference)) / np.sqrt(np.maximum(blocks(spread) / 64, 1e-30))
    print(f"per-pixel z: rms {np.sqrt((z ** 2).mean()):.3f}; 8x8 blocks: rms {np.sqrt((zb ** 2).mean()):.3f},"
          f" largest {np.abs(zb).max():.2f}; image mean {mean.reshape(-1, 3).mean(axis=0)}"
          f" against {reference.reshape(-1, 3).mean(axis=0)}")
    print("reference noise per pixel, RMS", np.sqrt(var.reshape(-1, 3).mean(axis=0)))


if __name__ == "__main__":
    main()
