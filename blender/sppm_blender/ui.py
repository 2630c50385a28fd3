"""The settings a user changes (Render Properties, engine SPPM), the
add-on's preferences (where `sppm` is), and their panels. Every default is
the renderer's own, said in the tooltip."""
import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

ADDON = __package__


class SppmPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    binary: StringProperty(
        name="sppm binary",
        description="The coordinator, `sppm` (its `sppm-worker` beside it); empty: found on PATH",
        subtype="FILE_PATH",
        default="",
    )

    def draw(self, context):
        self.layout.prop(self, "binary")


class SppmSettings(bpy.types.PropertyGroup):
    integrator: EnumProperty(
        name="Integrator",
        items=[
            ("sppm", "SPPM", "Stochastic progressive photon mapping: caustics and indirect light that converge"),
            ("ppm", "PPM", "Progressive photon mapping: the visible points of the first iteration throughout"),
            ("pt", "Path tracer", "The reference path tracer"),
            ("pm", "Photon mapping", "Classic photon mapping with final gathering"),
        ],
        default="sppm",
    )
    stop: EnumProperty(
        name="Stop",
        items=[
            ("COUNT", "Iterations", "A fixed number of iterations (SPPM, PPM) or samples a pixel (path tracer, photon mapping)"),
            ("TIME", "Time limit", "After the iteration (or pass) that crosses the time limit"),
            ("ERROR", "Target error", "When the estimated error is under the target for 95% of the pixels (SPPM, PPM)"),
        ],
        default="COUNT",
    )
    iterations: IntProperty(name="Iterations", default=0, min=0, description="SPPM/PPM iterations (0: the renderer's default, sppm render --help says which)")
    spp: IntProperty(name="Samples", default=0, min=0, max=1048576, description="Samples a pixel of the path tracer and photon mapping (0: the renderer's default)")
    time_limit: FloatProperty(name="Time limit", default=60.0, min=0.1, unit="TIME_ABSOLUTE", description="Seconds")
    target_error: FloatProperty(name="Target error", default=0.05, min=0.001, max=1.0, description="The relative error bound (0.05: 5%) at 90% confidence")
    photons_per_iteration: IntProperty(name="Photons per iteration", default=0, min=0, description="0: the renderer's default, the pixel count")
    initial_radius: FloatProperty(name="Initial radius", default=0.0, min=0.0, unit="LENGTH", description="0: 4 pixel footprints at each pixel's first surface (the renderer's default)")
    max_depth: IntProperty(name="Max bounces", default=0, min=0, description="0: unbounded (Russian roulette ends paths)")
    seed: IntProperty(name="Seed", default=0, min=0)
    snapshot_every: IntProperty(name="Show every", default=0, min=0, description="Iterations between images shown while rendering (0: after 1, 2, 4 ... 64, then every 64)")
    cluster: EnumProperty(
        name="Workers",
        items=[
            ("LOCAL", "This machine", "Local worker processes, started and stopped with the render"),
            ("LISTEN", "Listen for workers", "Workers on other machines join (sppm-worker --join ADDRESS --token ...)"),
            ("CONNECT", "Connect to workers", "Workers already running elsewhere (sppm-worker --listen ...)"),
        ],
        default="LOCAL",
    )
    workers: IntProperty(name="Local workers", default=1, min=0, max=1024, description="Local worker processes sharing the cores (1: one with every core; with Listen, 0: only workers that join)")
    listen: StringProperty(name="Listen on", default="0.0.0.0:7700", description="host:port for joining workers")
    connect: StringProperty(name="Worker addresses", default="", description="host:port,host:port,...")
    token: StringProperty(name="Token", default="", subtype="PASSWORD", description="The render's shared secret (given to sppm in SPPM_TOKEN, never on its command line)")


def settings_dict(s: SppmSettings) -> dict:
    """The settings as command.render_args takes them."""
    return {k: getattr(s, k) for k in SppmSettings.__annotations__}


class SppmPanel:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {"SPPM"}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class SPPM_PT_render(SppmPanel, bpy.types.Panel):
    bl_label = "SPPM"

    def draw(self, context):
        s = context.scene.sppm
        col = self.layout.column()
        col.use_property_split = True
        col.prop(s, "integrator")
        col.prop(s, "stop")
        if s.stop == "COUNT":
            col.prop(s, "iterations" if s.integrator in ("sppm", "ppm") else "spp")
        elif s.stop == "TIME":
            col.prop(s, "time_limit")
        else:
            col.prop(s, "target_error")
        if s.integrator in ("sppm", "ppm"):
            col.prop(s, "photons_per_iteration")
            col.prop(s, "initial_radius")
            col.prop(s, "snapshot_every")
        col.prop(s, "max_depth")
        col.prop(s, "seed")


class SPPM_PT_cluster(SppmPanel, bpy.types.Panel):
    bl_label = "Workers"
    bl_parent_id = "SPPM_PT_render"

    def draw(self, context):
        s = context.scene.sppm
        col = self.layout.column()
        col.use_property_split = True
        col.prop(s, "cluster")
        if s.cluster in ("LOCAL", "LISTEN"):
            col.prop(s, "workers")
        if s.cluster == "LISTEN":
            col.prop(s, "listen")
        if s.cluster == "CONNECT":
            col.prop(s, "connect")
        if s.cluster != "LOCAL":
            col.prop(s, "token")


CLASSES = (SppmPreferences, SppmSettings, SPPM_PT_render, SPPM_PT_cluster)


def blenders_panels():
    """Blender's own panels that apply to any engine (output size, colour
    management), whose engine sets SPPM joins."""
    for p in ("RENDER_PT_format", "RENDER_PT_output", "RENDER_PT_color_management"):
        panel = getattr(bpy.types, p, None)
        if panel is not None and hasattr(panel, "COMPAT_ENGINES"):
            yield panel


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.sppm = bpy.props.PointerProperty(type=SppmSettings)
    for panel in blenders_panels():
        panel.COMPAT_ENGINES.add("SPPM")


def unregister():
    for panel in blenders_panels():
        panel.COMPAT_ENGINES.discard("SPPM")
    del bpy.types.Scene.sppm
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
