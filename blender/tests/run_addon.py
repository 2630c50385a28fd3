"""Drives the SPPM add-on in Blender as a Python module (`pip install bpy`),
headless, for tests/blender.rs, which checks what it leaves behind:

    python3.11 blender/tests/run_addon.py --bin target/release --out DIR --case render|cancel|bad-scene|no-binary

Each case builds scenes/blender-room in Blender (its make_scene.py), installs
the add-on from its zip as a user would (Preferences > Add-ons > Install),
selects the engine SPPM and renders with F12's operator. It writes
DIR/CASE.json: the reports Blender showed (type and message), the render's
wall time and, for `render`, the render result saved as a multilayer EXR
(DIR/render.exr: every pass) and the add-on's files kept in DIR/kept/
(SPPM_BLENDER_KEEP) for the test to render again with `sppm render`.
"""
import argparse
import json
import os
import pathlib
import sys
import tempfile
import subprocess
import time

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parent.parent

a = argparse.ArgumentParser()
a.add_argument("--bin", required=True, help="the folder of sppm and sppm-worker")
a.add_argument("--out", required=True)
a.add_argument("--case", required=True, choices=["render", "cancel", "bad-scene", "no-binary", "unreachable"])
a.add_argument("--size", type=int, default=64)
a.add_argument("--iterations", type=int, default=8)
a.add_argument("--picture", help="also write the render result, denoised, and its guides side by side to this PNG (README)")
args = a.parse_args()
out = pathlib.Path(args.out).resolve()
out.mkdir(parents=True, exist_ok=True)

# Blender's user folders in a temporary one, so the add-on is installed
# there and not in the user's own Blender.
user = pathlib.Path(tempfile.mkdtemp(prefix="sppm-bpy-user-"))
os.environ["BLENDER_USER_SCRIPTS"] = str(user / "scripts")
os.environ["BLENDER_USER_CONFIG"] = str(user / "config")
os.environ["BLENDER_USER_EXTENSIONS"] = str(user / "extensions")

import bpy  # noqa: E402

sys.path.insert(0, str(REPO / "scenes" / "blender-room"))
import make_scene  # noqa: E402

scene = make_scene.build(for_cycles=False)
scene.render.resolution_x = scene.render.resolution_y = args.size

# The add-on as a user installs it: the zip blender/build.sh makes, through
# Blender's operator.
zip_path = user / "sppm_blender.zip"
subprocess.run(["sh", str(REPO / "blender" / "build.sh"), str(zip_path)], check=True, stdout=subprocess.DEVNULL)
bpy.ops.preferences.addon_install(filepath=str(zip_path))
bpy.ops.preferences.addon_enable(module="sppm_blender")
prefs = bpy.context.preferences.addons["sppm_blender"].preferences
binary = pathlib.Path(args.bin).resolve() / "sppm"
prefs.binary = str(binary) if args.case != "no-binary" else str(user / "no-such-sppm")

scene.render.engine = "SPPM"
s = scene.sppm
s.integrator = "sppm"
s.stop = "COUNT"
s.iterations = args.iterations
s.seed = 3
if args.case == "cancel":
    s.stop = "TIME"
    s.time_limit = 600.0
    s.snapshot_every = 4
if args.case == "unreachable":
    # Workers "already running" at an address where nothing listens.
    s.cluster = "CONNECT"
    s.connect = "127.0.0.1:9"
    s.token = "a-token-for-nobody"
if args.case == "bad-scene":
    # A material's emission past the renderer's bound (1e20 W/m^2 sr):
    # the renderer refuses the scene and names the material.
    mat = bpy.data.materials["panel"]
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Emission Strength"].default_value = 1e30

reports = []
# Blender's reports of a render in background mode reach the console, not
# a window: the engine's note() (which reports) is wrapped to keep them too.
engine_cls = bpy.types.RenderEngine.bl_rna_get_subclass_py("SPPM")
original_note = engine_cls.note


def note(self, kind, message):
    reports.append({"type": kind, "message": message})
    return original_note(self, kind, message)


engine_cls.note = note
shown = []
original_show = engine_cls.show


def show(self, status, fraction=None):
    shown.append({"status": status, "fraction": fraction})
    return original_show(self, status, fraction)


engine_cls.show = show
# Every image the engine put into the render result (snapshots, then the
# last): the module's fill(), counted.
engine_module = sys.modules[engine_cls.__module__]
filled = []
original_fill = engine_module.fill


def fill(result, out, with_passes):
    filled.append(time.monotonic())
    return original_fill(result, out, with_passes)


engine_module.fill = fill

if args.case == "cancel":
    # Escape, as the engine sees it: its test_break() (in stop_asked())
    # turns true 6 s in.
    started = time.monotonic()
    original_stop = engine_cls.stop_asked
    engine_cls.stop_asked = lambda self: time.monotonic() - started > 6.0 or original_stop(self)

# The compositor as a user sets it up to denoise: the Render Layers node's
# passes into Blender's Denoise node (OpenImageDenoise), and every pass and
# the denoised image into EXR files, DIR/CASE-NAME.exr, by a File Output
# node (in Blender 5.0.1 a multilayer file, from write_still or from this
# node, kept the first pass alone).
tree = bpy.data.node_groups.new("sppm compositing", "CompositorNodeTree")
scene.compositing_node_group = tree
layers = tree.nodes.new("CompositorNodeRLayers")
denoise = tree.nodes.new("CompositorNodeDenoise")
file_out = tree.nodes.new("CompositorNodeOutputFile")
file_out.directory = str(out) + "/"
file_out.file_name = f"{args.case}-"
file_out.format.media_type = "IMAGE"
file_out.format.file_format = "OPEN_EXR"
file_out.format.color_depth = "32"
file_out.format.exr_codec = "NONE"
tree.links.new(layers.outputs["Image"], denoise.inputs["Image"])
tree.links.new(layers.outputs["Denoising Albedo"], denoise.inputs["Albedo"])
tree.links.new(layers.outputs["Denoising Normal"], denoise.inputs["Normal"])
for name, kind, source in [
    ("image", "RGBA", layers.outputs["Image"]),
    ("albedo", "RGBA", layers.outputs["Denoising Albedo"]),
    ("normal", "VECTOR", layers.outputs["Denoising Normal"]),
    ("depth", "FLOAT", layers.outputs["Depth"]),
    ("error", "RGBA", layers.outputs["SPPM Error"]),
    ("denoised", "RGBA", denoise.outputs["Image"]),
]:
    file_out.file_output_items.new(kind, name)
    tree.links.new(source, file_out.inputs[name])

os.environ["SPPM_BLENDER_KEEP"] = str(out / "kept" / args.case)
scene.view_settings.view_transform = "Standard"
t0 = time.monotonic()
try:
    bpy.ops.render.render(write_still=False)
    raised = None
except RuntimeError as e:
    raised = str(e)
seconds = time.monotonic() - t0
kept = out / "kept" / args.case
(out / f"{args.case}.json").write_text(
    json.dumps(
        {
            "case": args.case,
            "reports": reports,
            "shown": shown,
            "filled": len(filled),
            "raised": raised,
            "seconds": seconds,
            "written": sorted(p.name for p in out.glob(f"{args.case}-*.exr")),
            "settings": {k: getattr(s, k) for k in type(s).__annotations__ if k != "token"},
            "size": [args.size, args.size],
            "blender": bpy.app.version_string,
        },
        indent=1,
    )
)
print(json.dumps({"case": args.case, "seconds": round(seconds, 2), "reports": reports}))

if args.picture and args.case == "render":
    # The render result, Blender's denoised image and the albedo and
    # normal passes, side by side, through the view transform "Standard"
    # (sRGB), as Blender's image editor shows them.
    import numpy as np

    tiles = []
    for name in ("image", "denoised", "albedo", "normal"):
        img = bpy.data.images.load(str(out / f"{args.case}-{name}.exr"))
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
        px = px.reshape(h, w, 4)
        if name == "normal":
            px[:, :, :3] = px[:, :, :3] * 0.5 + 0.5
        tiles.append(px)
    row = np.concatenate(tiles, axis=1)
    rgb = np.clip(row[:, :, :3], 0, 1)
    rgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * np.power(rgb, 1 / 2.4) - 0.055)
    row[:, :, :3] = rgb
    row[:, :, 3] = 1
    pic = bpy.data.images.new("picture", row.shape[1], row.shape[0], alpha=False, float_buffer=False)
    pic.colorspace_settings.name = "Non-Color"
    pic.pixels.foreach_set(row.ravel())
    pic.filepath_raw = str(pathlib.Path(args.picture).resolve())
    pic.file_format = "PNG"
    pic.save()
