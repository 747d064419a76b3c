"""Poke files written from Python (nlcs.PokeWriter), as a lab driving its own
bench writes them: read back bit for bit, a journal that survives a stop and
is resumed, bad arrays refused in one line, and a file that `nlcs imat`
takes exactly as the one `nlcs acquire` made from the same pokes."""
import h5py
import numpy as np
import pytest

import nlcs
from conftest import SOURCE, run_cli

SCENE = SOURCE / "tests" / "scenes" / "imat-small.toml"
POKE_ITERATIONS = 40  # as test_pokes_imat.py: quick; accuracy is the physics tests' business


def push_pull(num_actuators, amplitude, flat=None):
    """The flat, then +1 and -1 on each actuator in turn (what `nlcs acquire` plans)."""
    patterns = np.zeros((1 + 2 * num_actuators, num_actuators))
    for a in range(num_actuators):
        patterns[1 + 2 * a, a], patterns[2 + 2 * a, a] = 1.0, -1.0
    flat = np.zeros(num_actuators) if flat is None else flat
    return flat + amplitude * patterns, patterns


NY, NX = 160, 640  # the scene's detector.size


def camera_frames(count, seed):
    """`count` frames a 12-bit camera might give, uint16 (seeded)."""
    rng = np.random.default_rng(seed)
    return rng.integers(90, 4000, size=(count, NY, NX), dtype=np.uint16)


@pytest.fixture(scope="module")
def scene():
    return nlcs.Scene.load(str(SCENE))


def test_written_frames_read_back_bit_for_bit(scene, tmp_path):
    commands, patterns = push_pull(32, 25e-9)
    commands, patterns = commands[:4], patterns[:4]  # the flat and three pokes
    frames = camera_frames(4, seed=18)
    path = tmp_path / "lab.h5"
    w = nlcs.PokeWriter(str(path), scene, commands, 25e-9, pattern="pushpull", full_frames=True)
    assert (w.num_planned, w.num_completed, w.complete) == (4, 0, False)
    np.testing.assert_array_equal(w.command, commands[0])
    for k in range(3):
        w.append(frames[k])
    # A journal: the file is whole after every poke, and another process sees the three.
    p = nlcs.Pokes(str(path))
    assert (p.num_completed, p.complete) == (3, False)
    np.testing.assert_array_equal(p.mean_frame(2), frames[2])
    del w, p
    w = nlcs.PokeWriter.resume(str(path), commands)
    assert w.num_completed == 3
    read_back = commands[3] + 1e-12  # what the DM reported
    w.append(frames[3].astype(np.float64), applied_command=read_back)
    assert w.complete and w.command is None
    p = nlcs.Pokes(str(path))
    assert p.complete and p.full_frames and p.integer_counts and p.pattern == "pushpull" and p.source == "python"
    for k in range(4):
        np.testing.assert_array_equal(p.mean_frame(k), frames[k])
    np.testing.assert_array_equal(p.commands, commands)
    np.testing.assert_array_equal(p.patterns, patterns)
    np.testing.assert_array_equal(p.applied_command(3), read_back)
    np.testing.assert_array_equal(p.applied_command(1), commands[1])
    # Channel images are the ROIs cut from the frames, in electrons above bias.
    x, y, size = w.rois[1]
    with h5py.File(path, "r") as f:
        gain, bias = f["entry/detector"].attrs["gain_e_per_adu"], f["entry/detector"].attrs["bias_adu"]
    np.testing.assert_allclose(p.channel_image(1, 2).data, (frames[2][y:y + size, x:x + size] - bias) * gain,
                               rtol=1e-12)
    with pytest.raises(nlcs.InvalidArgument, match="already complete"):
        w.append(frames[0])
    # Compressed as nlcs acquire leaves it; the frames stay the same.
    assert nlcs.compress_pokes(str(path))[0]
    np.testing.assert_array_equal(nlcs.Pokes(str(path)).mean_frame(1), frames[1])


def test_bad_arrays_and_files(scene, tmp_path):
    commands, _ = push_pull(32, 25e-9)
    path = str(tmp_path / "bad.h5")
    with pytest.raises(ValueError, match=r"commands: expected a C-contiguous float64 2-D array, got dtype float32"):
        nlcs.PokeWriter(path, scene, commands.astype(np.float32), 25e-9)
    with pytest.raises(ValueError, match=r"commands: 31 columns, but the scene's DM has 32 active actuators"):
        nlcs.PokeWriter(path, scene, np.ascontiguousarray(commands[:, :31]), 25e-9)
    with pytest.raises(ValueError, match=r"commands: .*got a non-contiguous array"):
        nlcs.PokeWriter(path, scene, np.asfortranarray(commands), 25e-9)
    with pytest.raises(nlcs.InvalidArgument, match=r"poke plan: a command is not the flat"):
        nlcs.PokeWriter(path, scene, commands, 25e-9, patterns=np.zeros_like(commands))
    with pytest.raises(nlcs.InvalidArgument, match=r"poke plan: amplitude = 0 m: must be > 0"):
        nlcs.PokeWriter(path, scene, commands, 0.0)
    w = nlcs.PokeWriter(path, scene, commands, 25e-9)
    frame = camera_frames(1, seed=1)[0]
    with pytest.raises(ValueError, match=r"frame \(poke 0\): expected .* of shape \(160, 640\), got shape \(160, 639\)"):
        w.append(np.ascontiguousarray(frame[:, :-1]))
    with pytest.raises(ValueError, match=r"frame \(poke 0\): .*got dtype complex128"):
        w.append(frame.astype(np.complex128))
    with pytest.raises(ValueError, match=r"frame \(poke 0\): .*non-contiguous"):
        w.append(np.asfortranarray(frame))
    with pytest.raises(ValueError, match=r"rois: expected 4 arrays"):
        w.append_rois([frame])
    with pytest.raises(ValueError, match=r"applied_command: expected a float64 array of shape \(32,\)"):
        w.append(frame, applied_command=np.zeros(3))
    with pytest.raises(nlcs.InvalidArgument, match=r"is not a whole number of ADU"):
        w.append(frame + 0.25)
    with pytest.raises(nlcs.InvalidArgument, match=r"outside the detector's range"):
        w.append(frame.astype(np.float64) + 5000)
    assert w.num_completed == 0  # nothing was stored by the refused calls
    w.append(frame)
    assert w.num_completed == 1
    del w
    with pytest.raises(nlcs.IoError, match=r"already exists; nlcs will not overwrite it"):
        nlcs.PokeWriter(path, scene, commands, 25e-9)
    assert nlcs.Pokes(path).num_completed == 1  # untouched
    nlcs.PokeWriter(path, scene, commands, 25e-9, force=True)
    assert nlcs.Pokes(path).num_completed == 0


def test_nlcs_imat_takes_the_python_file_as_the_acquired_one(scene, tmp_path):
    """The pokes of `nlcs acquire` (simulated camera counts, 2 frames a poke)
    written again from Python, as a lab's own acquisition would: the same
    stored frames, and `nlcs imat` gives the same matrices from both files."""
    run_cli("acquire", SCENE, "-o", "acquired.h5", "--amplitude", "25nm", "--settle", "0", "--frames", 2,
            cwd=tmp_path)
    acquired = nlcs.Pokes(str(tmp_path / "acquired.h5"))
    assert acquired.frames_per_poke == 2 and acquired.integer_counts and not acquired.full_frames
    w = nlcs.PokeWriter(str(tmp_path / "python.h5"), scene, acquired.commands, acquired.amplitude,
                        pattern="pushpull", frames_per_poke=2)
    assert w.rois == [c["ROI"] for c in acquired.channels]
    for k in range(acquired.num_completed):
        # The camera's sum of two frames (the file's mean frame is that sum over 2, exact in float32).
        frame_sum = 2.0 * acquired.mean_frame(k).astype(np.float64)
        if k % 2:
            w.append(frame_sum, num_frames=2, applied_command=acquired.applied_command(k))
        else:
            rois = [np.ascontiguousarray(frame_sum[y:y + s, x:x + s]) for x, y, s in w.rois]
            w.append_rois(rois, num_frames=2, applied_command=acquired.applied_command(k))
    assert w.complete
    nlcs.compress_pokes(str(tmp_path / "python.h5"))
    with h5py.File(tmp_path / "acquired.h5", "r") as a, h5py.File(tmp_path / "python.h5", "r") as b:
        stored = [n for n in a["entry/pokes"] if n != "utc_time"]
        assert stored == [n for n in b["entry/pokes"] if n != "utc_time"] == ["applied_command", "crc32"]
        for name in stored:
            np.testing.assert_array_equal(a["entry/pokes"][name][...], b["entry/pokes"][name][...], err_msg=name)
        names = [f"channels/{c if isinstance(c, str) else c.decode()}/data"
                 for c in a["entry/channels"].attrs["order"]] + ["plan/commands", "plan/patterns"]
        for name in names:
            np.testing.assert_array_equal(a["entry"][name][...], b["entry"][name][...], err_msg=name)
    for name in ("acquired", "python"):
        run_cli("imat", SCENE, f"{name}.h5", "-o", f"imat-{name}.h5", "--poke-iterations", POKE_ITERATIONS,
                "--modes", 30, cwd=tmp_path)
    with h5py.File(tmp_path / "imat-acquired.h5", "r") as a, h5py.File(tmp_path / "imat-python.h5", "r") as b:
        for space in ("phase", "intensity"):
            for name in ("matrix", "control", "reference"):
                np.testing.assert_array_equal(a[f"entry/{space}/{name}"][...], b[f"entry/{space}/{name}"][...],
                                              err_msg=f"{space}/{name}")
