"""SPPM for Blender: renders the scene with `sppm render` (stochastic
progressive photon mapping), on this machine or a cluster, and fills
Blender's render result and passes. A map of the add-on:

- `engine`: the render engine "SPPM" (export, run, stream, stop);
- `export`: the scene through Blender's glTF exporter, its settings and
  what does not survive it;
- `command`: the renderer's command line and its progress lines (no bpy);
- `ui`: the settings, the panels and the preferences.
"""

bl_info = {
    "name": "SPPM",
    "author": "the sppm project",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "Render Properties > Render Engine > SPPM",
    "description": "Render with sppm, a distributed stochastic progressive photon mapper",
    "category": "Render",
}

if "bpy" in locals():
    import importlib

    for m in (command, export, ui, engine):  # noqa: F821 (a reload)
        importlib.reload(m)
import bpy  # noqa: F401, E402

from . import command, engine, export, ui  # noqa: E402


def register():
    ui.register()
    engine.register()


def unregister():
    engine.unregister()
    ui.unregister()
