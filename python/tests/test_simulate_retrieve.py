"""The Python route against the CLI's files on the paper's scene: the same
numbers, bit for bit, where the computation is the same."""
import h5py
import numpy as np
import pytest

import nlcs
from conftest import ITERATIONS, PAPER, SMALL


@pytest.fixture(scope="module")
def scene():
    return nlcs.Scene.load(str(PAPER), overrides=SMALL)


@pytest.fixture(scope="module")
def frames(scene):
    return nlcs.simulate(scene, frames=2)


def test_simulated_frames_are_the_cli_dataset(cli_run, frames, scene):
    with h5py.File(cli_run["run"], "r") as f:
        stored = f["entry/frames/data"][...]
        truth = f["entry/truth/pupil_phase"][...]
        amplitude = f["entry/truth/pupil_amplitude"][...]
        bias = f["entry/detector"].attrs["bias_adu"]
        gain = f["entry/detector"].attrs["gain_e_per_adu"]
        rois = {name: f[f"entry/channels/{name}/data"][...] for name in scene.channels()["name"]}
    assert len(frames) == 2
    for k, frame in enumerate(frames):
        assert frame.detector.data.dtype == np.uint16
        np.testing.assert_array_equal(frame.detector.data, stored[k])
        np.testing.assert_array_equal(frame.truth.data, truth[k])
        for image in frame.channels:
            # Electrons above bias from the stored ADU, as RunReader converts them.
            np.testing.assert_array_equal(image.data, (rois[image.plane][k].astype(np.float64) - bias) * gain)
            assert image.units == "e-" and image.pitch == (scene.pixel_pitch, scene.pixel_pitch)
    np.testing.assert_array_equal(nlcs.Simulator(scene).pupil.data, amplitude)


def test_dataset_reader_matches_the_simulator(cli_run, frames):
    d = nlcs.Dataset(str(cli_run["run"]))
    assert d.num_frames == 2 and d.has_truth and not d.noiseless
    for k in range(2):
        for c, image in enumerate(d.channel_images(k)):
            np.testing.assert_array_equal(image.data, frames[k].channels[c].data)
        np.testing.assert_array_equal(d.truth(k).data, frames[k].truth.data)
    assert [c["name"] for c in d.channels] == ["z100", "z140", "z180", "z220"]


def test_retrieve_dataset_is_the_cli_result(cli_run):
    r = nlcs.retrieve_dataset(str(cli_run["run"]), frame=1, iterations=ITERATIONS)
    with h5py.File(cli_run["result"], "r") as f:
        np.testing.assert_array_equal(r.phase.data, f["entry/phase/unwrapped"][...])
        np.testing.assert_array_equal(r.phase_wrapped.data, f["entry/phase/wrapped"][...])
        np.testing.assert_array_equal(r.amplitude.data, f["entry/phase/amplitude"][...])
        np.testing.assert_array_equal(r.zernike, f["entry/zernike/coefficients"][...])
        np.testing.assert_array_equal(r.residual.data, f["entry/residual/data"][...])
        assert r.phase.pitch[0] == f["entry/phase/unwrapped"].attrs["pitch_m"]
    s = cli_run["summary"]
    assert r.iterations == s["iterations"] and r.termination == s["termination"]
    assert r.final_cost == s["final_cost"] or abs(r.final_cost / s["final_cost"] - 1) < 1e-9  # JSON keeps 10 digits
    assert r.residual_rms_waves == pytest.approx(s["residual_rms_waves"], rel=1e-9)
    summary = r.summary
    assert set(summary) >= {"algorithm", "iterations", "initial_cost", "final_cost", "termination", "seconds"}
    assert summary["seconds"] > 0 and len(summary["cost_history"]) > 0


def test_read_result_is_what_was_written(cli_run, tmp_path):
    r = nlcs.retrieve_dataset(str(cli_run["run"]), frame=1, iterations=ITERATIONS)
    cli = nlcs.read_result(str(cli_run["result"]))
    for name in ("phase", "phase_wrapped", "amplitude", "mask", "residual"):
        np.testing.assert_array_equal(getattr(cli, name).data, getattr(r, name).data)
        assert getattr(cli, name).pitch == getattr(r, name).pitch
    np.testing.assert_array_equal(cli.zernike, r.zernike)
    assert (cli.iterations, cli.termination, cli.final_cost) == (r.iterations, r.termination, r.final_cost)
    assert cli.residual_rms_waves == r.residual_rms_waves
    # The scene's first line names the dataset as each opened it (the CLI by a relative path).
    assert cli.scene_toml.split("\n", 1)[1] == r.scene_toml.split("\n", 1)[1]
    np.testing.assert_array_equal(cli.summary["cost_history"], r.summary["cost_history"])
    # What the solver saw, the same from the CLI's file as from the module's retrieval.
    assert [p["name"] for p in cli.solver_planes] == [p["name"] for p in r.solver_planes] and cli.solver_planes
    for a, b in zip(cli.solver_planes, r.solver_planes):
        assert (a["z_eff"], a["scale"], a["focal"]) == (b["z_eff"], b["scale"], b["focal"]) and a["z_eff"] > 0
        np.testing.assert_array_equal(a["amplitude"].data, b["amplitude"].data)
        np.testing.assert_array_equal(a["weight"].data, b["weight"].data)
        assert a["amplitude"].data.shape == cli.phase.data.shape
    np.testing.assert_array_equal(cli.pupil_amplitude.data, r.pupil_amplitude.data)
    r.write(str(tmp_path / "again.h5"))
    again = nlcs.read_result(str(tmp_path / "again.h5"))
    np.testing.assert_array_equal(again.phase.data, r.phase.data)
    with pytest.raises(nlcs.IoError, match="not an nlcs result file"):
        nlcs.read_result(str(cli_run["run"]))


def test_retrieve_from_arrays_is_retrieve_from_the_dataset(cli_run, frames, scene):
    from_file = nlcs.retrieve_dataset(str(cli_run["run"]), frame=1, iterations=ITERATIONS)
    images = [im.data for im in frames[1].channels]
    from_arrays = nlcs.retrieve(scene, images, truth=frames[1].truth, iterations=ITERATIONS)
    np.testing.assert_array_equal(from_arrays.phase.data, from_file.phase.data)
    np.testing.assert_array_equal(from_arrays.zernike, from_file.zernike)
    assert from_arrays.residual_rms_waves == from_file.residual_rms_waves
    # nlcs.Image inputs are read as their data; float32 input is widened exactly.
    again = nlcs.retrieve(scene, frames[1].channels, iterations=ITERATIONS)
    np.testing.assert_array_equal(again.phase.data, from_file.phase.data)
    assert again.residual is None and again.residual_rms_waves is None
    rounded = [im.astype(np.float32) for im in images]
    r32 = nlcs.retrieve(scene, rounded, iterations=ITERATIONS)
    r64 = nlcs.retrieve(scene, [im.astype(np.float64) for im in rounded], iterations=ITERATIONS)
    np.testing.assert_array_equal(r32.phase.data, r64.phase.data)


def test_result_and_dataset_files_written(tmp_path, cli_run, scene):
    r = nlcs.retrieve_dataset(str(cli_run["run"]), frame=1, iterations=ITERATIONS)
    r.write(str(tmp_path / "result.h5"))
    with h5py.File(tmp_path / "result.h5", "r") as f:
        assert f.attrs["nlcs_schema"] == "nlcs.result"
        np.testing.assert_array_equal(f["entry/phase/unwrapped"][...], r.phase.data)
        assert f["entry/provenance"].attrs["command_line"].startswith("python: nlcs.retrieve_dataset")
    with pytest.raises(nlcs.IoError, match="exists"):
        r.write(str(tmp_path / "result.h5"))
    r.write(str(tmp_path / "result.h5"), force=True)
    seen = []
    assert nlcs.simulate_to_file(scene, str(tmp_path / "run.h5"), frames=2, progress=seen.append) == 2
    assert [(p.stage, p.done, p.total) for p in seen] == [("simulate: frames", 1, 2), ("simulate: frames", 2, 2)]
    with h5py.File(tmp_path / "run.h5", "r") as mine, h5py.File(cli_run["run"], "r") as cli:
        np.testing.assert_array_equal(mine["entry/frames/data"][...], cli["entry/frames/data"][...])
