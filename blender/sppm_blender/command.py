"""The `sppm render` command line from the add-on's settings, and the
renderer's progress lines read back. Plain Python, no bpy: the settings come
in as a mapping, so that this part is the same in and out of Blender.

The progress line is what `sppm render` writes on standard error every
`--progress-every` seconds when it is not a terminal
(coordinator/src/commands/render.rs):

    sppm: progress: 12 of 64, iterations, 0.35 M photons/s, 1 worker, error 9.72% (median) after 4 s
"""
import re
from dataclasses import dataclass
from typing import Optional

# The guides `--aovs` writes beside the image, and the Blender pass each fills.
AOVS = ("albedo", "normal", "depth")

PROGRESS = re.compile(
    r"^sppm: progress: (?P<done>\d+)(?: of (?P<of>\d+))?(?:, (?P<msg>.*?))? after (?P<secs>\d+) s$"
)
PHOTONS = re.compile(r"(?P<rate>[0-9.]+) M (?P<unit>photons|samples)/s")
ERROR = re.compile(r"error (?P<median>[0-9.]+)% \(median\)")
COVERAGE = re.compile(r"(?P<share>[0-9.]+)% of pixels under (?P<target>[0-9.]+)%")


@dataclass
class Progress:
    """One progress line, read."""

    done: int
    of: Optional[int]
    seconds: int
    rate: Optional[float] = None  # M photons (or samples) a second
    unit: str = "photons"
    median_error: Optional[float] = None  # a fraction
    coverage: Optional[float] = None  # share of pixels under the target

    def fraction(self, time_limit: float, target_coverage: float) -> float:
        """How far the render is, in [0, 1]: the iterations of a fixed
        count, the time of a time limit, the share of pixels under an
        error target, whichever is furthest."""
        f = 0.0
        if self.of:
            f = max(f, self.done / self.of)
        if time_limit > 0:
            f = max(f, self.seconds / time_limit)
        if self.coverage is not None and target_coverage > 0:
            f = max(f, self.coverage / target_coverage)
        return min(f, 1.0)

    def status(self) -> str:
        """Blender's status line: iterations, rate, error."""
        parts = [f"iteration {self.done}" + (f" of {self.of}" if self.of else "")]
        if self.rate is not None:
            parts.append(f"{self.rate:.2f} M {self.unit}/s")
        if self.median_error is not None:
            parts.append(f"error {self.median_error * 100:.2f}% (median)")
        if self.coverage is not None:
            parts.append(f"{self.coverage * 100:.1f}% of pixels under the target")
        return ", ".join(parts)


def parse_progress(line: str) -> Optional[Progress]:
    """A progress line of `sppm render`, or None for any other line."""
    m = PROGRESS.match(line.strip())
    if not m:
        return None
    p = Progress(
        done=int(m["done"]),
        of=int(m["of"]) if m["of"] else None,
        seconds=int(m["secs"]),
    )
    msg = m["msg"] or ""
    if r := PHOTONS.search(msg):
        p.rate, p.unit = float(r["rate"]), r["unit"]
    if e := ERROR.search(msg):
        p.median_error = float(e["median"]) / 100
    if c := COVERAGE.search(msg):
        p.coverage = float(c["share"]) / 100
    return p


def errors(stderr_lines) -> list:
    """The renderer's own words for why it failed: its `error:` lines (the
    prefix dropped), else its last line."""
    lines = [l.strip() for l in stderr_lines if l.strip()]
    said = [l[len("error: "):] for l in lines if l.startswith("error: ")]
    if said:
        return said
    return lines[-1:] or ["sppm render failed and said nothing"]


def warnings(stderr_lines) -> list:
    """The renderer's warnings (about the scene, mostly), prefix dropped."""
    return [l.strip()[len("warning: "):] for l in stderr_lines if l.strip().startswith("warning: ")]


def render_args(s, scene: str, out: str, width: int, height: int, lens=None) -> list:
    """`sppm render`'s arguments (after the binary) for settings `s`, a
    mapping with the add-on's setting names (ui.SppmSettings). `lens` is
    (aperture radius, focus distance) in metres from Blender's camera, or
    None for a pinhole. The token is never here: it goes in SPPM_TOKEN."""
    a = [
        "render", scene,
        "--out", out,
        "--width", str(width),
        "--height", str(height),
        "--integrator", s["integrator"],
        "--seed", str(s["seed"]),
        "--aovs", ",".join(AOVS),
        "--progress-every", "1",
    ]
    progressive = s["integrator"] in ("sppm", "ppm")
    if s["stop"] == "TIME":
        a += ["--time-limit", f"{s['time_limit']:g}"]
    elif s["stop"] == "ERROR":
        if not progressive:
            raise ValueError("a target error is for the sppm and ppm integrators")
        a += ["--target-error", f"{s['target_error']:g}"]
    elif progressive and s["iterations"] > 0:
        a += ["--iterations", str(s["iterations"])]
    elif not progressive and s["spp"] > 0:
        a += ["--spp", str(s["spp"])]
    if progressive:
        if s["photons_per_iteration"] > 0:
            a += ["--photons-per-iteration", str(s["photons_per_iteration"])]
        if s["initial_radius"] > 0:
            a += ["--initial-radius", f"{s['initial_radius']:g}"]
        if s["snapshot_every"] > 0:
            a += ["--snapshot-every", str(s["snapshot_every"])]
    if s["max_depth"] > 0:
        a += ["--max-depth", str(s["max_depth"])]
    if lens is not None:
        aperture, focus = lens
        a += ["--aperture", f"{aperture:g}", "--focus-distance", f"{focus:g}"]
    cluster = s["cluster"]
    if cluster == "LOCAL":
        if s["workers"] > 0:
            a += ["--workers", str(s["workers"])]
    elif cluster == "LISTEN":
        # Local workers beside the ones that join; 0: only those.
        a += ["--listen", s["listen"], "--workers", str(s["workers"])]
    elif cluster == "CONNECT":
        addrs = [x.strip() for x in s["connect"].split(",") if x.strip()]
        if not addrs:
            raise ValueError("no worker address to connect to (Workers: host:port,...)")
        a += ["--connect", ",".join(addrs)]
    return a
