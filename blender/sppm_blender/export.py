"""The Blender scene as the renderer reads it: written by Blender's own glTF
exporter, with the settings that keep what the renderer reads
(docs/scene-conventions.md), one fix-up of the file, and a warning for each
part of the scene that the export loses.

The exporter's settings, and why:
- `GLTF_SEPARATE`: the buffers and images beside the .gltf, as the renderer
  reads them (a .glb would do too).
- `export_apply`: modifiers applied (subdivision, mirror ...), as rendered.
- `export_normals`, `export_tangents`: smooth shading's vertex normals, and
  Blender's MikkTSpace tangents for normal maps (the ones Cycles uses).
- `export_cameras`, `export_lights`: the scene's camera and its point, spot
  and sun lights.
- `export_import_convert_lighting_mode = "COMPAT"`: light intensities in
  watts a steradian (a point light's W / 4 pi) and a sun's in W/m^2, the
  radiometric units the renderer reads; the default ("SPEC") multiplies by
  683 lm/W.
- `export_yup`: glTF's +Y up (the renderer's normals come back in that frame).
- `export_animations = False`: the scene as it is at the frame being
  rendered. With animations the file holds them, and the renderer sees an
  animated scene at animation time 0 (the first frame) unless given
  `--shutter`; without, each node's transform is the current frame's.

The fix-up: a material with transmission and no `KHR_materials_volume`
is thin-walled in glTF (no refraction). Blender renders it as a solid of
glass, so it is given a volume (`thicknessFactor` 1), keeping its IOR.
"""
import json
import pathlib

import bpy

EXPORT_SETTINGS = dict(
    export_format="GLTF_SEPARATE",
    export_apply=True,
    export_normals=True,
    export_tangents=True,
    export_cameras=True,
    export_lights=True,
    export_import_convert_lighting_mode="COMPAT",
    export_yup=True,
    export_animations=False,
    use_selection=False,
    use_visible=True,
    export_extras=True,
)


def lost_in_export(scene) -> list:
    """What the renderer will not see of `scene`, each a warning naming it."""
    out = []
    world = scene.world
    if world is not None and world.use_nodes and world.node_tree:
        bg = world.node_tree.nodes.get("Background")
        if bg is not None:
            colour = bg.inputs["Color"]
            lit = colour.is_linked or max(colour.default_value[:3]) > 0
            if lit and bg.inputs["Strength"].default_value > 0:
                out.append(f"world '{world.name}': its light is not rendered (sppm has no environment light)")
    for obj in scene.objects:
        if not obj.visible_get():
            continue
        if obj.type == "LIGHT":
            light = obj.data
            if light.type == "AREA":
                out.append(f"light '{obj.name}': area lights are not in glTF; use a mesh with an emissive material")
            elif light.type in ("POINT", "SPOT") and light.shadow_soft_size > 0:
                out.append(f"light '{obj.name}': rendered as a point (its radius {light.shadow_soft_size:g} m, soft shadows, is not in glTF)")
            elif light.type == "SUN" and light.angle > 0:
                out.append(f"light '{obj.name}': rendered as a parallel light (its angle, soft shadows, is not in glTF)")
        if obj.type in ("VOLUME", "CURVES", "POINTCLOUD"):
            out.append(f"object '{obj.name}': {obj.type.lower()} objects are not exported to glTF")
        if obj.type == "MESH" and any(p.settings.render_type != "NONE" for p in obj.particle_systems):
            out.append(f"object '{obj.name}': particles and hair are not exported to glTF")
    for mat in bpy.data.materials:
        if mat.users == 0 or not mat.use_nodes or mat.node_tree is None:
            continue
        output = next((n for n in mat.node_tree.nodes if n.type == "OUTPUT_MATERIAL" and n.is_active_output), None)
        if output is None:
            continue
        surface = output.inputs["Surface"]
        shader = surface.links[0].from_node if surface.is_linked else None
        if shader is None:
            continue
        if shader.type not in ("BSDF_PRINCIPLED", "EMISSION", "BSDF_DIFFUSE", "BSDF_GLASS"):
            out.append(
                f"material '{mat.name}': its {shader.bl_label} node is not Principled BSDF; "
                "the glTF exporter writes what it can of it (base colour, roughness, metallic, "
                "emission, transmission) and drops the rest"
            )
        if output.inputs["Displacement"].is_linked:
            out.append(f"material '{mat.name}': displacement is not in glTF (normal maps are)")
    return out


def make_glass_solid(gltf_path: pathlib.Path) -> list:
    """Gives every transmissive material without a volume one of
    thickness 1 (a solid, as Blender renders it); the names it changed."""
    doc = json.loads(gltf_path.read_text())
    changed = []
    for m in doc.get("materials", []):
        ext = m.setdefault("extensions", {})
        t = ext.get("KHR_materials_transmission", {}).get("transmissionFactor", 0)
        if t > 0 and "KHR_materials_volume" not in ext:
            ext["KHR_materials_volume"] = {"thicknessFactor": 1.0}
            changed.append(m.get("name", "?"))
        if not ext:
            del m["extensions"]
    if changed:
        used = doc.setdefault("extensionsUsed", [])
        if "KHR_materials_volume" not in used:
            used.append("KHR_materials_volume")
        gltf_path.write_text(json.dumps(doc, indent=1))
    return changed


def lens(scene):
    """Blender's depth of field as the renderer's thin lens: (aperture
    radius, focus distance) in metres, or None for a pinhole. The aperture's
    radius is the focal length over twice the f-number."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA" or not cam.data.dof.use_dof:
        return None
    dof = cam.data.dof
    unit = scene.unit_settings.scale_length or 1.0
    radius = cam.data.lens / 1000.0 / (2.0 * dof.aperture_fstop)
    if dof.focus_object is not None:
        # Along the view axis, as the renderer measures it.
        to = dof.focus_object.matrix_world.translation - cam.matrix_world.translation
        forward = -(cam.matrix_world.to_3x3().col[2].normalized())
        focus = max(to.dot(forward), 1e-3)
    else:
        focus = dof.focus_distance
    return radius, focus * unit


def export(scene, folder: pathlib.Path):
    """Writes `scene` to folder/scene.gltf; (path, warnings)."""
    if scene.camera is None:
        raise ExportError("the scene has no camera (Scene Properties, Camera)")
    path = folder / "scene.gltf"
    # The exporter writes the scene of the context; the render's scene may
    # be another one of the file.
    window_scene = bpy.context.window.scene if bpy.context.window else None
    if window_scene is not None and window_scene != scene:
        bpy.context.window.scene = scene
    try:
        result = bpy.ops.export_scene.gltf(filepath=str(path), **EXPORT_SETTINGS)
    finally:
        if window_scene is not None and window_scene != scene:
            bpy.context.window.scene = window_scene
    if "FINISHED" not in result or not path.is_file():
        raise ExportError(f"Blender's glTF exporter did not write {path}")
    warnings = lost_in_export(scene)
    for name in make_glass_solid(path):
        warnings.append(f"material '{name}': transmissive, exported as solid glass (KHR_materials_volume, thickness 1)")
    return path, warnings


class ExportError(Exception):
    pass

