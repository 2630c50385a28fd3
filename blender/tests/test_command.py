"""The add-on's command line and progress lines, without Blender:
python3 -m unittest blender/tests/test_command.py (tests/blender.rs runs it)."""
import pathlib
import sys
import unittest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "sppm_blender"))
import command  # noqa: E402

SETTINGS = dict(
    integrator="sppm", stop="COUNT", iterations=8, spp=64, time_limit=60.0, target_error=0.05,
    photons_per_iteration=0, initial_radius=0.0, max_depth=0, seed=3, snapshot_every=0,
    cluster="LOCAL", workers=1, listen="0.0.0.0:7700", connect="", token="secret",
)


class Progress(unittest.TestCase):
    def test_a_progress_line_with_and_without_a_length_and_an_error(self):
        p = command.parse_progress(
            "sppm: progress: 12 of 64, iterations, 0.35 M photons/s, 1 worker, error 9.72% (median) after 4 s\n"
        )
        self.assertEqual((p.done, p.of, p.seconds, p.rate), (12, 64, 4, 0.35))
        self.assertAlmostEqual(p.median_error, 0.0972)
        self.assertAlmostEqual(p.fraction(0, 0), 12 / 64)
        p = command.parse_progress(
            "sppm: progress: 40, iterations, 0.30 M photons/s, 2 workers, error 3.10% (median), "
            "80.0% of pixels under 5.00% after 30 s"
        )
        self.assertIsNone(p.of)
        self.assertAlmostEqual(p.coverage, 0.8)
        self.assertAlmostEqual(p.fraction(60, 0), 0.5)
        self.assertAlmostEqual(p.fraction(0, 0.95), 0.8 / 0.95)
        self.assertIn("error 3.10% (median)", p.status())
        self.assertIsNone(command.parse_progress("warning: scene.gltf: something"))

    def test_errors_are_the_renderers_own_words(self):
        said = ["sppm: listening\n", "error: scene.gltf: material 4: emission: too bright\n"]
        self.assertEqual(command.errors(said), ["scene.gltf: material 4: emission: too bright"])
        self.assertEqual(command.errors(["thread panicked\n"]), ["thread panicked"])
        self.assertEqual(command.warnings(["warning: a.gltf: x\n"]), ["a.gltf: x"])


class Arguments(unittest.TestCase):
    def args(self, **change):
        return command.render_args({**SETTINGS, **change}, "s.gltf", "o.exr", 64, 48)

    def test_the_defaults_and_the_guides(self):
        a = self.args()
        self.assertEqual(a[:2], ["render", "s.gltf"])
        self.assertIn("--aovs", a)
        self.assertEqual(a[a.index("--aovs") + 1], "albedo,normal,depth")
        self.assertEqual(a[a.index("--iterations") + 1], "8")
        self.assertNotIn("secret", " ".join(a), "the token goes in SPPM_TOKEN")
        self.assertNotIn("--photons-per-iteration", a)
        # 0: the renderer's own default, not a second copy of it.
        self.assertNotIn("--iterations", self.args(iterations=0))
        self.assertNotIn("--spp", self.args(integrator="pt", spp=0))

    def test_each_stop_and_integrator(self):
        self.assertIn("--time-limit", self.args(stop="TIME"))
        self.assertIn("--target-error", self.args(stop="ERROR"))
        with self.assertRaises(ValueError):
            self.args(stop="ERROR", integrator="pt")
        a = self.args(integrator="pt")
        self.assertIn("--spp", a)
        self.assertNotIn("--iterations", a)

    def test_the_cluster(self):
        a = self.args(cluster="LISTEN", workers=0)
        self.assertEqual(a[a.index("--listen") + 1], "0.0.0.0:7700")
        self.assertEqual(a[a.index("--workers") + 1], "0")
        a = self.args(cluster="CONNECT", connect=" a:1, b:2 ")
        self.assertEqual(a[a.index("--connect") + 1], "a:1,b:2")
        with self.assertRaises(ValueError):
            self.args(cluster="CONNECT", connect=" ")


if __name__ == "__main__":
    unittest.main()
