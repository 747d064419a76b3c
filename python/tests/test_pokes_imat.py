"""Poke files, interaction matrices and calibration from Python against the
CLI on the small imat scene (a noiseless push-pull set from `nlcs acquire`)."""
import h5py
import numpy as np
import pytest

import nlcs
from conftest import SOURCE, run_cli

SCENE = SOURCE / "tests" / "scenes" / "imat-small.toml"
POKE_ITERATIONS = 40  # few evaluations per poke keep this quick; the physics tests check accuracy


@pytest.fixture(scope="module")
def cli_imat(tmp_path_factory):
    work = tmp_path_factory.mktemp("imat")
    run_cli("acquire", SCENE, "-o", "pokes.h5", "--noiseless", "--amplitude", "25nm", "--settle", "0", cwd=work)
    run_cli("imat", SCENE, "pokes.h5", "-o", "imat.h5", "--poke-iterations", POKE_ITERATIONS, "--modes", 30, cwd=work)
    return work


def test_pokes_reader(cli_imat):
    p = nlcs.Pokes(str(cli_imat / "pokes.h5"))
    assert p.complete and p.num_completed == p.num_planned == 65 and p.pattern == "pushpull"
    assert p.amplitude == pytest.approx(25e-9) and p.commands.shape == (65, 32) and p.patterns.shape == (65, 32)
    np.testing.assert_allclose(p.commands[1] - p.commands[0], 25e-9 * p.patterns[1], atol=1e-18)
    image = p.channel_image(2, 1)
    size = p.channels[2]["ROI"][2]
    assert image.shape == (size, size) and image.units == "e-" and image.plane == p.channels[2]["name"]
    assert p.applied_command(1).shape == (32,)
    with pytest.raises(nlcs.InvalidArgument, match="poke 65: the file has pokes 0..64"):
        p.channel_image(0, 65)


def test_interaction_matrices_are_the_cli_file(cli_imat, tmp_path):
    scene = nlcs.Scene.load(str(SCENE))
    seen = []
    m = nlcs.interaction_matrices(scene, str(cli_imat / "pokes.h5"), poke_iterations=POKE_ITERATIONS, modes=30,
                                  progress=seen.append)
    assert [p.done for p in seen if p.stage == "imat: pokes"][-1] == 65
    with h5py.File(cli_imat / "imat.h5", "r") as f:
        # Intensity space (stretched images, no FFT): bit for bit.
        np.testing.assert_array_equal(m.intensity["matrix"], f["entry/intensity/matrix"][...])
        np.testing.assert_array_equal(m.intensity["control"], f["entry/intensity/control"][...])
        # Phase space: the same calls, but each poke's 40 L-BFGS evaluations run on FFTW
        # plans that may differ from the CLI process's in their last bits (FFTW picks
        # codelets by the buffers' alignment, which differs between processes), and the
        # warm-started retrieval amplifies that to a few 1e-4 of the largest response (seen:
        # 4.5e-4); 1e-3 still tells another computation: 30 or 50 evaluations per poke instead
        # of 40 move it by 4.2e-3 and 2.6e-3.
        cli_phase = f["entry/phase/matrix"][...]
        difference = np.abs(m.phase["matrix"] - cli_phase).max() / np.abs(cli_phase).max()
        assert difference < 1e-3, difference
        for space in ("phase", "intensity"):
            mine = getattr(m, space)
            assert mine["modes_kept"] == 30 and mine["regularization"] == "modes"
    m.write(str(tmp_path / "imat.h5"))
    back = nlcs.read_imat(str(tmp_path / "imat.h5"))
    np.testing.assert_array_equal(back.phase["control"], m.phase["control"])
    assert back.num_actuators == 32 and back.num_pokes == 65
    assert back.pupil_mask.data.sum() == m.phase["matrix"].shape[0]
    with pytest.raises(ValueError, match="threshold, modes and tikhonov exclude each other"):
        nlcs.interaction_matrices(scene, str(cli_imat / "pokes.h5"), modes=3, tikhonov=0.1)


def test_calibration_stops_at_the_callbacks_exception(cli_imat, tmp_path):
    class Stop(Exception):
        pass

    reports = []

    def stop_at_three(p):
        reports.append(p)
        if len(reports) == 3:
            raise Stop("stopped by the callback")

    # The fit runs inside NLopt's C code: the exception raised at the global stage's third report
    # ends the call when the next stage (local) begins, and the callback hears nothing after it.
    out = tmp_path / "calibrated.toml"
    with pytest.raises(Stop):
        nlcs.calibrate(str(SCENE), str(cli_imat / "pokes.h5"), str(out), global_evaluations=20,
                       progress=stop_at_three)
    assert len(reports) == 3 and reports[0].stage == "calibrate: global" and reports[0].done == 0
    assert not out.exists()
