"""Poke files, interaction matrices and calibration from Python against the
CLI on the small imat scene (a noiseless push-pull set from `nlcs acquire`)."""
import os
import signal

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
        # Phase space: the same calls on the same FFTW plans (the module opens the CLI's wisdom
        # store, conftest.py), so bit for bit too. Without the store this process times its own
        # plans, and 2 runs of 4 differed by 2.2e-4 of the largest response (docs/package.md).
        np.testing.assert_array_equal(m.phase["matrix"], f["entry/phase/matrix"][...])
        np.testing.assert_array_equal(m.phase["control"], f["entry/phase/control"][...])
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


def test_calibration_stops_within_an_evaluation(cli_imat, tmp_path):
    class Stop(Exception):
        pass

    reports = []

    def stop_at_three(p):
        reports.append(p)
        if p.stage == "calibrate: global" and p.done == 3:
            raise Stop("stopped by the callback")

    # The exception raised at the global stage's third evaluation stops NLopt within that
    # evaluation (nlopt_force_stop), not when the next stage begins: the exception's note names
    # the library's last progress report (one per model evaluation), heard by the callback or not.
    out = tmp_path / "calibrated.toml"
    with pytest.raises(Stop) as stopped:
        nlcs.calibrate(str(SCENE), str(cli_imat / "pokes.h5"), str(out), global_evaluations=200,
                       progress=stop_at_three)
    assert [(p.stage, p.done) for p in reports] == [("calibrate: global", k) for k in range(4)]
    assert stopped.value.__notes__ == ["nlcs: stopped at 'calibrate: global' 3/200"]
    assert not out.exists()


def test_ctrl_c_stops_calibration_within_an_evaluation(cli_imat, tmp_path):
    # SIGINT as Ctrl-C sends it, at the fifth evaluation of the local stage: the signal is seen at
    # the next report (the sink checks for signals before calling back), so at most one more
    # model evaluation runs before KeyboardInterrupt leaves the call.
    reports = []

    def interrupt_at_five(p):
        reports.append(p)
        if p.stage == "calibrate: local" and p.done == 5:
            os.kill(os.getpid(), signal.SIGINT)

    out = tmp_path / "calibrated.toml"
    with pytest.raises(KeyboardInterrupt) as stopped:
        nlcs.calibrate(str(SCENE), str(cli_imat / "pokes.h5"), str(out), global_evaluations=4,
                       local_evaluations=2000, progress=interrupt_at_five)
    note = stopped.value.__notes__[-1]
    stage, done = note.split("'")[1], int(note.split()[-1].split("/")[0])
    assert stage == "calibrate: local" and 5 <= done <= 6, note
    assert reports[-1].stage == "calibrate: local" and reports[-1].done in (5, 6)
    assert not out.exists()
