"""Scenes and the design report: the same as the CLI's."""
import json
import math
import subprocess

import numpy as np
import pytest

import nlcs
from conftest import PAPER, SMALL, cli_binary


def test_paper_channels_table():
    scene = nlcs.Scene.load(str(PAPER))
    t = scene.channels()
    assert t["name"] == ["z100", "z140", "z180", "z220"]
    # The paper's numbers (DESIGN.md): z_eff = z f / (f - z), S = f / (f - z), exact to rounding.
    np.testing.assert_allclose(t["z"], [0.100, 0.140, 0.180, 0.220], rtol=1e-12)
    np.testing.assert_allclose(t["z_eff"], [0.150, 0.2625, 0.450, 0.825], rtol=1e-12)
    np.testing.assert_allclose(t["S"], [1.5, 1.875, 2.5, 3.75], rtol=1e-12)
    assert t["regime"] == ["before-focus"] * 4
    assert t["ABCD"].shape == (4, 2, 2)
    # z_eff = B / A and det = 1 for every channel.
    a, b = t["ABCD"][:, 0, 0], t["ABCD"][:, 0, 1]
    np.testing.assert_allclose(b / a, t["z_eff"], rtol=1e-12)
    np.testing.assert_allclose(np.linalg.det(t["ABCD"]), 1.0, atol=1e-12)
    # N_F = a^2 / (lambda z_eff) with a = 1 mm, lambda = 633 nm.
    np.testing.assert_allclose(t["N_F"], 1e-6 / (633e-9 * t["z_eff"]), rtol=1e-9)
    assert t["ROI"].shape == (4, 3) and (t["ROI"][:, 2] > 0).all()


def test_to_toml_round_trip_and_overrides():
    scene = nlcs.Scene.load(str(PAPER), overrides={"lens.focal_length": "500 mm", "turbulence.seed": 7})
    # The scene remembers where it came from (the TOML's first line says so).
    again = nlcs.Scene.from_toml(scene.to_toml(), origin=str(PAPER))
    assert again == scene and again.to_toml() == scene.to_toml()
    assert "seed = 7" in scene.to_toml()
    z_eff = scene.channels()["z_eff"]
    np.testing.assert_allclose(z_eff, [0.1 * 0.5 / 0.4, 0.14 * 0.5 / 0.36, 0.18 * 0.5 / 0.32, 0.22 * 0.5 / 0.28],
                               rtol=1e-12)
    # The same overrides as --set strings, last wins.
    other = nlcs.Scene.load(str(PAPER), overrides=['lens.focal_length="400 mm"', 'lens.focal_length="500 mm"',
                                                   "turbulence.seed=7"])
    assert other == scene


@pytest.mark.parametrize("fmt,flag", [("table", []), ("json", ["--json"])])
def test_design_report_is_the_cli_output(fmt, flag):
    scene = nlcs.Scene.load(str(PAPER))
    cli = subprocess.run([cli_binary(), "design", str(PAPER), *flag], capture_output=True, text=True, check=True)
    assert scene.design_report(fmt) == cli.stdout
    if fmt == "json":
        json.loads(scene.design_report("json"))


def test_image_sampling():
    scene = nlcs.Scene.load(str(PAPER), overrides=SMALL)
    sim = nlcs.Simulator(scene)
    pupil = sim.pupil
    g = sim.pupil_grid
    assert pupil.shape == (g.ny, g.nx) and pupil.pitch == (g.dx, g.dy)
    assert pupil.origin == (g.nx // 2, g.ny // 2)
    assert pupil.x[g.nx // 2] == 0.0 and math.isclose(pupil.x[1] - pupil.x[0], g.dx)
    left, right, bottom, top = pupil.extent
    assert math.isclose(right - left, g.nx * g.dx) and math.isclose(top - bottom, g.ny * g.dy)
    assert np.asarray(pupil) is pupil.data  # no copy
