#!/usr/bin/env python3.11
"""Builds scenes/blender-room with Blender's own Python module (`pip install
bpy`, Python 3.11) and exports it with Blender's glTF exporter, as a user's
file would be made; with --render it also renders the reference with Cycles
from the same Blender scene.

    python3.11 make_scene.py                      # writes scene.gltf, scene.bin, *.png
    python3.11 make_scene.py --render --samples 8192 --size 128 --seed 1 --out cycles1.exr

The room (Blender Z up; the exporter writes glTF's +Y up): a 2 x 2 x 2 m box
open towards the camera, lit by a double-sided emissive panel under the
ceiling, holding
- a smooth-shaded UV sphere and a smooth-shaded, subdivided Suzanne (NORMAL),
- a back wall with a tangent-space normal map and Blender's MikkTSpace
  tangents (TANGENT),
- a plant card cut out by its texture's alpha (alpha clip: MASK, 0.5),
- a cube of absorbing glass (transmission, IOR 1.5, KHR_materials_volume).
Every opaque material is Lambertian (Principled BSDF, metallic 0,
Specular IOR Level 0, which Blender exports as specularFactor 0) so that the
two renderers' material models meet. For the render, three Cycles terms
glTF does not have are set to mean what the file means (README.md: how
much each would differ): the bump map correction off, the shadow-terminator
offsets 0, and the absorption colour converted to glTF's law.
"""
import argparse
import math
import pathlib
import sys

import bpy
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
TEX = 256  # texture side, texels


def principled(name, color, *, emission=None, strength=0.0, transmission=0.0, ior=1.5,
               specular_level=0.0):
    """A Principled BSDF material; double-sided (Cycles shades both sides)."""
    m = bpy.data.materials.new(name)
    m.use_backface_culling = False
    b = m.node_tree.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (*color, 1.0)
    b.inputs["Metallic"].default_value = 0.0
    b.inputs["Roughness"].default_value = 1.0 if transmission == 0.0 else 0.0
    b.inputs["Specular IOR Level"].default_value = specular_level
    b.inputs["IOR"].default_value = ior
    b.inputs["Transmission Weight"].default_value = transmission
    if emission is not None:
        b.inputs["Emission Color"].default_value = (*emission, 1.0)
        b.inputs["Emission Strength"].default_value = strength
    return m


def image(name, pixels, colorspace):
    """A packed-to-disk PNG image from an (H, W, 4) float array, row 0 at the top."""
    h, w, _ = pixels.shape
    img = bpy.data.images.new(name, w, h, alpha=True)
    # Blender stores rows bottom-up.
    img.pixels.foreach_set(np.ascontiguousarray(pixels[::-1]).ravel().astype(np.float32))
    img.filepath_raw = str(HERE / f"{name}.png")
    img.file_format = "PNG"
    img.save()
    img.colorspace_settings.name = colorspace
    return img


def bump_normals():
    """A normal map of 4 x 4 round bumps (spherical caps), tangent space, +Y up the image."""
    y, x = np.mgrid[0:TEX, 0:TEX] + 0.5
    u, v = (x / TEX * 4) % 1 - 0.5, (1 - y / TEX) * 4 % 1 - 0.5  # v up the image
    r2 = u * u + v * v
    inside = r2 < 0.4 ** 2
    # The cap of a sphere of radius 0.5 seen from above, flattened by 0.5.
    h = np.sqrt(np.maximum(0.25 - r2, 1e-9))
    nx = np.where(inside, 0.5 * u / h, 0.0)
    ny = np.where(inside, 0.5 * v / h, 0.0)
    n = np.stack([nx, ny, np.ones_like(nx)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    rgba = np.concatenate([n * 0.5 + 0.5, np.ones_like(nx)[..., None]], -1)
    return rgba


def plant_texture():
    """Five leaves (ellipses fanned from the bottom centre) with alpha 1, 0 around them."""
    y, x = np.mgrid[0:TEX, 0:TEX] + 0.5
    px, py = x / TEX - 0.5, 1 - y / TEX  # origin at the bottom centre, y up
    alpha = np.zeros((TEX, TEX))
    for angle in (-60, -30, 0, 30, 60):
        a = math.radians(angle)
        # Leaf frame: along = towards the tip, across = perpendicular.
        along = px * math.sin(a) + py * math.cos(a)
        across = px * math.cos(a) - py * math.sin(a)
        leaf = ((along - 0.45) / 0.42) ** 2 + (across / 0.11) ** 2 < 1
        alpha = np.maximum(alpha, leaf)
    green = np.stack([0.10 + 0.1 * py, 0.45 + 0.2 * py, 0.08 + 0 * py], -1)
    return np.concatenate([green, alpha[..., None]], -1)


def textured(mat, img, socket, *, normal_map=False, clip=False):
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    b = nodes["Principled BSDF"]
    t = nodes.new("ShaderNodeTexImage")
    t.image = img
    t.interpolation = "Linear"
    if normal_map:
        nm = nodes.new("ShaderNodeNormalMap")
        nm.space = "TANGENT"
        nm.inputs["Strength"].default_value = 1.0
        links.new(t.outputs["Color"], nm.inputs["Color"])
        links.new(nm.outputs["Normal"], b.inputs["Normal"])
        return
    links.new(t.outputs["Color"], b.inputs[socket])
    if clip:
        # Alpha clip as the exporter recognises it: Math Round -> MASK, cutoff 0.5.
        r = nodes.new("ShaderNodeMath")
        r.operation = "ROUND"
        links.new(t.outputs["Alpha"], r.inputs[0])
        links.new(r.outputs[0], b.inputs["Alpha"])


def absorbing(mat, color, distance, for_cycles):
    """KHR_materials_volume on a glass material: the glTF Material Output group's
    Thickness makes the exporter write the extension, a Volume Absorption node
    its attenuationColor and attenuationDistance (= 1 / Density). Cycles absorbs
    with sigma = (1 - Color) Density, glTF with sigma = -ln(c) / d, so the render
    gets Color = 1 + ln(c) per channel: the same sigma (README.md)."""
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    group = bpy.data.node_groups.get("glTF Material Output")
    if group is None:
        group = bpy.data.node_groups.new("glTF Material Output", "ShaderNodeTree")
        group.interface.new_socket("Occlusion", socket_type="NodeSocketFloat")
        group.interface.new_socket("Thickness", socket_type="NodeSocketFloat")
        group.nodes.new("NodeGroupOutput")
        group.nodes.new("NodeGroupInput")
    g = nodes.new("ShaderNodeGroup")
    g.node_tree = group
    g.inputs["Thickness"].default_value = 1.0
    va = nodes.new("ShaderNodeVolumeAbsorption")
    c = [1 + math.log(x) for x in color] if for_cycles else list(color)
    va.inputs["Color"].default_value = (*c, 1.0)
    va.inputs["Density"].default_value = 1.0 / distance
    links.new(va.outputs["Volume"], nodes["Material Output"].inputs["Volume"])
    if hasattr(mat.cycles, "homogeneous_volume"):  # Blender < 5 asks; 5 detects it
        mat.cycles.homogeneous_volume = True


def quad(name, corners, mat):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(corners, [], [(0, 1, 2, 3)])
    mesh.uv_layers.new(name="UVMap")
    for loop, uv in zip(mesh.uv_layers[0].data, [(0, 0), (1, 0), (1, 1), (0, 1)]):
        loop.uv = uv
    mesh.materials.append(mat)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def build(for_cycles):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene

    white = principled("white", (0.75, 0.75, 0.75))
    red = principled("red", (0.63, 0.065, 0.05))
    green = principled("green", (0.14, 0.45, 0.09))
    wall = principled("bumpy wall", (0.7, 0.68, 0.62))
    textured(wall, image("wall_normal", bump_normals(), "Non-Color"), None, normal_map=True)
    plant = principled("plant", (1, 1, 1))
    textured(plant, image("plant", plant_texture(), "sRGB"), "Base Color", clip=True)
    light = principled("panel", (0, 0, 0), emission=(1.0, 0.85, 0.6), strength=12.0)
    blue = principled("blue", (0.2, 0.35, 0.7))
    orange = principled("orange", (0.8, 0.45, 0.15))
    glass = principled("glass", (1, 1, 1), transmission=1.0, specular_level=0.5)
    absorbing(glass, (0.9, 0.55, 0.45), 0.2, for_cycles)

    # The room: x in [-1, 1], y in [-1, 1] (the camera looks along +y), z in [0, 2].
    quad("floor", [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], white)
    quad("ceiling", [(-1, 1, 2), (1, 1, 2), (1, -1, 2), (-1, -1, 2)], white)
    quad("back", [(-1, 1, 0), (1, 1, 0), (1, 1, 2), (-1, 1, 2)], wall)
    quad("left", [(-1, -1, 0), (-1, 1, 0), (-1, 1, 2), (-1, -1, 2)], red)
    quad("right", [(1, 1, 0), (1, -1, 0), (1, -1, 2), (1, 1, 2)], green)
    quad("panel", [(-0.3, -0.3, 1.97), (-0.3, 0.3, 1.97), (0.3, 0.3, 1.97), (0.3, -0.3, 1.97)], light)
    quad("plant", [(0.35, 0.55, 0.0), (0.95, 0.55, 0.0), (0.95, 0.55, 0.9), (0.35, 0.55, 0.9)], plant)

    # Smooth-shaded objects.
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.3, location=(-0.5, 0.3, 0.3))
    sphere = bpy.context.object
    bpy.ops.object.shade_smooth()
    sphere.data.materials.append(blue)
    bpy.ops.mesh.primitive_monkey_add(size=0.5, location=(0.1, 0.5, 0.25), rotation=(0, 0, math.radians(200)))
    monkey = bpy.context.object
    monkey.modifiers.new("subdivision", "SUBSURF").levels = 1
    bpy.ops.object.shade_smooth()
    monkey.data.materials.append(orange)
    # Absorbing glass, flat-shaded, 5 mm above the floor: a face on the floor's
    # plane would leave which of the two a ray meets first to each renderer.
    bpy.ops.mesh.primitive_cube_add(size=0.36, location=(0.45, -0.25, 0.185), rotation=(0, 0, math.radians(30)))
    bpy.context.object.data.materials.append(glass)
    for obj in (sphere, monkey):
        # Cycles' shadow-terminator offsets: off (README.md: ours differs, and
        # does not show at the test's 8 x 8 blocks).
        obj.cycles.shadow_terminator_geometry_offset = 0.0
        obj.cycles.shadow_terminator_offset = 0.0
    for mat in bpy.data.materials:
        # Cycles' bump map correction (a shadowing term on diffuse light
        # under a normal map, Conty Estevez et al. 2019): off, as glTF has
        # none; with it the mapped wall is 1% darker (README.md).
        mat.cycles.use_bump_map_correction = False

    cam_data = bpy.data.cameras.new("camera")
    cam_data.sensor_fit = "VERTICAL"
    cam_data.angle_y = math.radians(42)
    cam = bpy.data.objects.new("camera", cam_data)
    cam.location = (0, -3.6, 1.0)
    cam.rotation_euler = (math.radians(90), 0, 0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = 256
    scene.render.resolution_percentage = 100

    world = bpy.data.worlds.new("black")
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world
    return scene


def export():
    build(for_cycles=False)
    bpy.ops.export_scene.gltf(
        filepath=str(HERE / "scene.gltf"),
        export_format="GLTF_SEPARATE",
        export_cameras=True,
        export_apply=True,
        # Tangents from Blender's MikkTSpace, as Cycles uses: a reader's own may differ
        # (the validator warns about runtime-generated tangent spaces).
        export_tangents=True,
        export_lights=False,
    )


def render(samples, seed, out, size):
    scene = build(for_cycles=True)
    scene.render.engine = "CYCLES"
    scene.render.resolution_x = scene.render.resolution_y = size
    c = scene.cycles
    c.device = "CPU"
    c.samples = samples
    c.seed = seed
    c.use_adaptive_sampling = False
    c.use_denoising = False
    for k in ("max_bounces", "diffuse_bounces", "glossy_bounces", "transmission_bounces",
              "transparent_max_bounces", "volume_bounces"):
        setattr(c, k, 1024)
    c.min_light_bounces = 0
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.blur_glossy = 0.0
    c.caustics_reflective = c.caustics_refractive = True
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    scene.view_settings.view_transform = "Standard"
    scene.render.film_transparent = False
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.image_settings.exr_codec = "ZIP"
    scene.render.filepath = str(pathlib.Path(out).resolve())
    bpy.ops.render.render(write_still=True)


def main():
    argv = sys.argv[1:]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--render", action="store_true", help="render with Cycles instead of exporting")
    p.add_argument("--samples", type=int, default=1024)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--out", default="cycles.exr")
    a = p.parse_args(argv)
    if a.render:
        render(a.samples, a.seed, a.out, a.size)
    else:
        export()


if __name__ == "__main__":
    main()
