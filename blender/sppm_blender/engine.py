"""The render engine "SPPM": F12 exports the scene (export.py), runs
`sppm render` (command.py) and shows its snapshots as they are written,
with Blender's progress bar and status line driven by the renderer's
progress lines. Escape sends the renderer SIGINT, its Ctrl-C: it stops
after the iteration in progress and writes the image, which is kept.

Passes: Combined (the image), Denoising Albedo and Denoising Normal (for
the compositor's Denoise node, OpenImageDenoise), Depth (Z) and, for SPPM
and PPM, "SPPM Error" (the estimated error bound, RGB). The renderer's
normals are in glTF's frame (+Y up); Blender's are +Z up, so they are
turned back: (x, y, z) -> (x, -z, y)."""
import os
import pathlib
import queue
import shutil
import signal
import subprocess
import tempfile
import threading
import time

import bpy
import numpy as np

from . import command, export, ui

# Pass name, channels, channel ids, type: as Cycles names its own, so the
# compositor's Denoise node finds them where users look.
PASSES = (
    ("Denoising Albedo", 3, "RGB", "COLOR"),
    ("Denoising Normal", 3, "XYZ", "VECTOR"),
    ("Depth", 1, "Z", "VALUE"),
    ("SPPM Error", 3, "RGB", "COLOR"),
)

# Seconds the renderer gets to stop after Escape (one iteration, then the
# image) before it is terminated, and then killed.
STOP_GRACE = 60.0


def find_binary() -> str:
    """The `sppm` binary: the add-on's preference, else PATH."""
    prefs = bpy.context.preferences.addons.get(ui.ADDON)
    given = prefs.preferences.binary if prefs else ""
    if given:
        path = bpy.path.abspath(given)
        if not os.access(path, os.X_OK):
            raise FileNotFoundError(f"sppm binary {path} (the SPPM add-on's preferences) is not an executable file")
        return path
    found = shutil.which("sppm")
    if found is None:
        raise FileNotFoundError(
            "sppm is not on PATH: build it (cargo build --release) and set its path in "
            "Edit > Preferences > Add-ons > SPPM, or put target/release on PATH"
        )
    return found


def load_pixels(path: pathlib.Path):
    """An EXR as Blender reads it: (width, height, float32 RGBA rows, bottom
    row first, as a render result's)."""
    img = bpy.data.images.load(str(path), check_existing=False)
    try:
        w, h = img.size
        a = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(a)
    finally:
        bpy.data.images.remove(img)
    return w, h, a.reshape(h * w, 4)


def fill(result, out: pathlib.Path, with_passes: bool):
    """Copies the image at `out` (and the files beside it) into `result`;
    a file of another size than the result is not this render's, and
    raises RuntimeError."""
    w, h, rgba = load_pixels(out)
    if (w, h) != (result.resolution_x, result.resolution_y):
        raise RuntimeError(f"{out} is {w} x {h}, the render {result.resolution_x} x {result.resolution_y}")
    layer = result.layers[0]
    rgba[:, 3] = 1.0
    layer.passes["Combined"].rect = rgba
    if not with_passes:
        return
    stem = out.with_suffix("")
    for name, channels, _, _ in PASSES:
        file = {
            "Denoising Albedo": f"{stem}.albedo.exr",
            "Denoising Normal": f"{stem}.normal.exr",
            "Depth": f"{stem}.depth.exr",
            "SPPM Error": f"{stem}.error.exr",
        }[name]
        p = layer.passes.get(name)
        if p is None or not os.path.isfile(file):
            continue
        pw, ph, v = load_pixels(pathlib.Path(file))
        if (pw, ph) != (w, h):
            raise RuntimeError(f"{file} is {pw} x {ph}, the image {w} x {h}")
        if name == "Denoising Normal":
            v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
        p.rect = v[:, :channels]


def _lines(stream, into: queue.Queue, kept: list):
    for line in stream:
        kept.append(line)
        into.put(line)
    into.put(None)


class SppmRenderEngine(bpy.types.RenderEngine):
    bl_idname = "SPPM"
    bl_label = "SPPM"
    bl_use_preview = False
    bl_use_postprocess = True

    def note(self, kind: str, message: str):
        """A report in Blender's report area ("ERROR", "WARNING", "INFO")."""
        self.report({kind}, message)

    def show(self, status: str, fraction=None):
        """Blender's status line and, if given, its progress bar (0 to 1)."""
        self.update_stats("", status)
        if fraction is not None:
            self.update_progress(fraction)

    def stop_asked(self) -> bool:
        """Whether the user pressed Escape (or closed the render)."""
        return self.test_break()

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        for name, channels, ids, kind in PASSES:
            self.register_pass(scene, renderlayer, name, channels, ids, kind)

    def render(self, depsgraph):
        scene = depsgraph.scene
        r = scene.render
        width = r.resolution_x * r.resolution_percentage // 100
        height = r.resolution_y * r.resolution_percentage // 100
        for name, channels, ids, _ in PASSES:
            self.add_pass(name, channels, ids)
        # SPPM_BLENDER_KEEP=DIR keeps the export and the renderer's files
        # in DIR (emptied first), for a look or a test.
        keep = os.environ.get("SPPM_BLENDER_KEEP")
        if keep:
            folder = pathlib.Path(keep)
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
        else:
            folder = pathlib.Path(tempfile.mkdtemp(prefix="sppm-blender-"))
        try:
            self._render(scene, width, height, folder)
        finally:
            if not keep:
                shutil.rmtree(folder, ignore_errors=True)

    def _render(self, scene, width, height, folder: pathlib.Path):
        try:
            binary = find_binary()
            self.show("SPPM: exporting the scene to glTF")
            gltf, lost = export.export(scene, folder)
            s = ui.settings_dict(scene.sppm)
            out = folder / "render.exr"
            args = command.render_args(s, str(gltf), str(out), width, height, export.lens(scene))
        except (FileNotFoundError, export.ExportError, ValueError) as e:
            self.note("ERROR", str(e))
            return
        for w in lost:
            self.note("WARNING", w)
        env = dict(os.environ)
        if s["token"]:
            env["SPPM_TOKEN"] = s["token"]
        try:
            proc = subprocess.Popen(
                [binary] + args,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                stdin=subprocess.DEVNULL,
                env=env,
                text=True,
                start_new_session=True,
            )
        except OSError as e:
            self.note("ERROR", f"cannot run {binary}: {e}")
            return
        result = self.begin_result(0, 0, width, height)
        try:
            self._follow(proc, s, out, result)
        except Exception as e:
            # Whatever went wrong here, the renderer does not outlive it.
            proc.kill()
            proc.wait()
            self.end_result(result, cancel=True)
            self.note("ERROR", f"SPPM add-on: {type(e).__name__}: {e} (the render was stopped)")

    def _follow(self, proc, s, out: pathlib.Path, result):
        """Shows the render of `proc` in `result` as it goes, until it
        ends, and ends the result."""
        lines: queue.Queue = queue.Queue()
        said: list = []
        reader = threading.Thread(target=_lines, args=(proc.stderr, lines, said), daemon=True)
        reader.start()
        summary: list = []
        threading.Thread(target=lambda: summary.extend(proc.stdout), daemon=True).start()

        progressive = s["integrator"] in ("sppm", "ppm")
        time_limit = s["time_limit"] if s["stop"] == "TIME" else 0.0
        # sppm render's --target-coverage default: the share of pixels the
        # progress bar's end stands for (the add-on does not set it).
        target_coverage = 0.95 if s["stop"] == "ERROR" else 0.0
        shown_mtime = None
        stopping_since = None
        while proc.poll() is None:
            if stopping_since is None and self.stop_asked():
                proc.send_signal(signal.SIGINT)
                stopping_since = time.monotonic()
                self.show("SPPM: stopping after this iteration")
            if stopping_since is not None:
                waited = time.monotonic() - stopping_since
                if waited > 2 * STOP_GRACE:
                    proc.kill()
                elif waited > STOP_GRACE:
                    proc.terminate()
            while True:
                try:
                    line = lines.get_nowait()
                except queue.Empty:
                    break
                p = command.parse_progress(line) if line else None
                if p is not None:
                    self.show(f"SPPM: {p.status()}", p.fraction(time_limit, target_coverage))
            try:
                m = out.stat().st_mtime_ns
            except FileNotFoundError:
                m = None
            if m is not None and m != shown_mtime:
                shown_mtime = m
                try:
                    fill(result, out, with_passes=True)
                    self.update_result(result)
                except RuntimeError:
                    pass  # unreadable for a moment: the next poll
            time.sleep(0.1)
        reader.join(timeout=5)
        code = proc.returncode
        for w in command.warnings(said):
            self.note("WARNING", f"sppm: {w}")
        if code in (0, 130) and out.is_file():
            fill(result, out, with_passes=True)
            self.end_result(result)
            done = "stopped" if code == 130 else "done"
            last = summary[0].strip() if summary else ""
            self.show(f"SPPM: {done}. {last}", 1.0)
            if not progressive and code == 130:
                self.note("WARNING", "sppm: stopped; the path tracer and photon mapping keep no partial image")
        else:
            self.end_result(result, cancel=True)
            for e in command.errors(said):
                self.note("ERROR", f"sppm: {e}")


def register():
    bpy.utils.register_class(SppmRenderEngine)


def unregister():
    bpy.utils.unregister_class(SppmRenderEngine)
