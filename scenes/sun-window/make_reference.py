#!/usr/bin/env python3
"""Renders scenes/sun-window/reference.exr and reference.variance.exr with
Mitsuba 3 (3.9.1), an independent renderer, from the meshes and settings
of make_scene.py, with Mitsuba's particle tracer (`ptracer`): light paths
from the sun, each vertex connected to the camera. A path tracer cannot
render this scene's caustic (sun, mirror, ceiling: a delta light seen
through a delta reflection); a particle tracer can, and it can render
everything the camera sees here, since the camera sees only diffuse
surfaces (make_scene.py keeps the mirror out of sight).

The sun is Mitsuba's `directionalarea` emitter on a rectangle outside the
window, across the beam, large enough to cover the window's cross-section,
with a `null` BSDF (nothing inside the room can hit it or be shadowed by
it). Along the beam this is the same light as a `directional` one: the
rays of a directional light that miss the rectangle miss the window too,
and land on the room's outside, black (the walls are one-sided). It wastes
none of its particles on the outside. `--check` renders the scene both
ways, and with the `path` integrator with the mirror left out (the path
tracer then finds every light path), and prints how far apart they are.

    python3 -m venv /tmp/mi && /tmp/mi/bin/pip install mitsuba==3.9.1 numpy
    apt-get install libllvm19
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM-19.so \\
        /tmp/mi/bin/python make_reference.py PASSES SPP [--check]
"""
import importlib.util
import pathlib
import sys
import tempfile

import mitsuba as mi
import numpy as np

here = pathlib.Path(__file__).parent


def sibling(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


s = sibling("sun_window_scene", here / "make_scene.py")
# PLY files and the reference's statistics as two-rooms writes them.
rooms = sibling("two_rooms_reference", here / "../two-rooms/make_reference.py")


def sun_rectangle():
    """The `directionalarea` rectangle: across the beam, 3 m back along it
    from the window's centre (wholly outside the room), its half sizes
    covering the window's cross-section with 10 cm to spare."""
    d = np.array(s.sun())
    z0, z1, y0, y1 = s.WINDOW
    centre = np.array([-s.X, (y0 + y1) / 2, (z0 + z1) / 2])
    # u across the beam with no x component, v = d x u.
    u = np.cross(d, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    corners = [np.array([-s.X, y, z]) - centre for y in (y0, y1) for z in (z0, z1)]
    hu = max(abs(c @ u) for c in corners) + 0.1
    hv = max(abs(c @ v) for c in corners) + 0.1
    o = centre - 3.0 * d
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = u * hu, v * hv, d, o
    # Wholly outside the room: every corner at x < -X.
    for a in (-1, 1):
        for b in (-1, 1):
            assert (o + a * hu * u + b * hv * v)[0] < -s.X, "the sun's rectangle reaches into the room"
    return mi.ScalarTransform4f(m.tolist())


def scene(tmp, integrator="ptracer", emitter="area", mirror=True):
    d = {"type": "scene",
         "integrator": {"type": integrator, "max_depth": -1, "rr_depth": 5, "hide_emitters": False},
         "sensor": rooms.sensor(s.CAMERA, s.SIZE)}
    for name, mat, tris in s.meshes():
        if mat == "mirror" and not mirror:
            continue
        path = f"{tmp}/{name}.ply"
        rooms.ply(path, tris)
        rgb = {"type": "rgb", "value": s.MATERIALS[mat]}
        bsdf = ({"type": "conductor", "material": "none", "specular_reflectance": rgb} if mat == "mirror"
                else {"type": "diffuse", "reflectance": rgb})
        d[name] = {"type": "ply", "filename": path, "face_normals": True, "bsdf": bsdf}
    e = s.SUN["irradiance"]
    if emitter == "area":
        d["sun"] = {"type": "rectangle", "to_world": sun_rectangle(), "bsdf": {"type": "null"},
                    "emitter": {"type": "directionalarea", "radiance": {"type": "rgb", "value": (e,) * 3}}}
    else:
        d["sun"] = {"type": "directional", "direction": s.sun(), "irradiance": {"type": "rgb", "value": (e,) * 3}}
    return mi.load_dict(d)


def render(sc, passes, spp, seed0=0):
    imgs = []
    for k in range(passes):
        imgs.append(np.array(mi.render(sc, spp=spp, seed=seed0 + k), dtype=np.float64))
        print(f"pass {k + 1} of {passes} done", flush=True)
    return np.stack(imgs)


def compare(name, a, b):
    """Mean of each, and their difference against its standard error."""
    ma, mb = a.mean(axis=0), b.mean(axis=0)
    se = np.sqrt(a.var(axis=0, ddof=1) / len(a) + b.var(axis=0, ddof=1) / len(b))
    h, w, _ = ma.shape
    blocks = lambda x: x.reshape(h // 8, 8, w // 8, 8, 3).mean(axis=(1, 3))
    diff = blocks(ma) - blocks(mb)
    sb = np.sqrt(blocks(se ** 2) / 64)
    print(f"{name}: means {ma.mean():.6f} and {mb.mean():.6f} (difference {(ma.mean() - mb.mean()) / mb.mean():+.3%}); "
          f"8x8 blocks: RMS difference / RMS standard error {np.sqrt((diff ** 2).mean()) / np.sqrt((sb ** 2).mean()):.2f}")


def main():
    passes, spp = int(sys.argv[1]), int(sys.argv[2])
    mi.set_variant("llvm_ad_rgb")
    with tempfile.TemporaryDirectory() as tmp:
        if "--check" in sys.argv:
            area = render(scene(tmp), passes, spp, 1000)
            directional = render(scene(tmp, emitter="directional"), passes, spp * 8, 2000)
            compare("ptracer, directionalarea against directional", area, directional)
            pt = render(scene(tmp, "path", "directional", mirror=False), passes, spp, 3000)
            pa = render(scene(tmp, mirror=False), passes, spp, 4000)
            compare("no mirror, ptracer (directionalarea) against path (directional)", pa, pt)
            return
        stack = render(scene(tmp), passes, spp)
    rooms.write(here, stack)


if __name__ == "__main__":
    main()
