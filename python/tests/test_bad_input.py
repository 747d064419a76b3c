"""Bad arrays and bad scenes: one-line exceptions of the expected class,
carrying the library's message (the CLI prints the same line)."""
import subprocess

import numpy as np
import pytest

import nlcs
from conftest import PAPER, SMALL, cli_binary


@pytest.fixture(scope="module")
def scene():
    return nlcs.Scene.load(str(PAPER), overrides=SMALL)


@pytest.fixture(scope="module")
def images(scene):
    return [im.data for im in nlcs.simulate(scene)[0].channels]


def test_exception_classes():
    assert issubclass(nlcs.InputError, nlcs.Error) and issubclass(nlcs.InputError, ValueError)
    for e in (nlcs.SceneError, nlcs.IoError, nlcs.InvalidArgument, nlcs.UsageError, nlcs.HardwareError):
        assert issubclass(e, nlcs.InputError)
    assert issubclass(nlcs.Error, RuntimeError) and not issubclass(nlcs.InternalError, ValueError)


def one_line(e):
    text = str(e.value)
    assert "\n" not in text and text
    return text


def test_wrong_dtype(scene, images):
    bad = list(images)
    bad[1] = images[1].astype(np.int64)
    with pytest.raises(ValueError) as e:
        nlcs.retrieve(scene, bad)
    assert one_line(e).startswith("images[1] (channel z140): expected a C-contiguous float64 or float32 array")
    assert "got dtype int64" in str(e.value)


def test_wrong_shape(scene, images):
    bad = list(images)
    bad[2] = images[2][:-1]
    n = images[2].shape[0]
    with pytest.raises(ValueError) as e:
        nlcs.retrieve(scene, bad)
    assert f"of shape ({n}, {n}), got shape ({n - 1}, {n})" in one_line(e)


def test_not_contiguous(scene, images):
    bad = list(images)
    bad[0] = np.asfortranarray(images[0])
    with pytest.raises(ValueError) as e:
        nlcs.retrieve(scene, bad)
    assert "non-contiguous" in one_line(e) and "ascontiguousarray" in str(e.value)
    bad[0] = [[0.0]]
    with pytest.raises(ValueError, match="got a list"):
        nlcs.retrieve(scene, bad)


def test_wrong_count(scene, images):
    with pytest.raises(ValueError, match="3 channel images given, the scene has 4 channels"):
        nlcs.retrieve(scene, images[:3])


def test_no_light_is_refused(scene, images):
    dark = [np.zeros_like(images[0])] + list(images[1:])
    with pytest.raises(nlcs.IoError) as e:
        nlcs.retrieve(scene, dark)
    assert one_line(e).startswith("images: ")


def cli_error(*args):
    done = subprocess.run([cli_binary(), *args], capture_output=True, text=True)
    assert done.returncode == 1
    line = done.stderr.strip().splitlines()[-1]
    prefix = f"nlcs {args[0]}: error: "
    assert line.startswith(prefix), line
    return line[len(prefix):]


def test_bad_scene_carries_the_cli_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace('name = "paper-sim-f300"', 'name = "x"\nfocal_lenght = 3'))
    with pytest.raises(nlcs.SceneError) as e:
        nlcs.Scene.load(str(bad))
    assert one_line(e) == cli_error("design", str(bad))
    assert str(bad) in str(e.value)


def test_bad_override_and_missing_file(tmp_path):
    with pytest.raises(nlcs.SceneError) as e:
        nlcs.Scene.load(str(PAPER), overrides={"lens.focal_length": "-3 mm"})
    assert one_line(e) == cli_error("design", str(PAPER), "--set", 'lens.focal_length="-3 mm"')
    with pytest.raises(nlcs.SceneError) as e:
        nlcs.Scene.load(str(tmp_path / "absent.toml"))
    assert one_line(e) == cli_error("design", str(tmp_path / "absent.toml"))
    with pytest.raises(TypeError, match="overrides: a value of type dict"):
        nlcs.Scene.load(str(PAPER), overrides={"lens.focal_length": {}})


def test_bad_files(tmp_path):
    not_h5 = tmp_path / "run.h5"
    not_h5.write_text("not HDF5")
    with pytest.raises(nlcs.IoError) as e:
        nlcs.Dataset(str(not_h5))
    assert str(not_h5) in one_line(e)
    with pytest.raises(nlcs.IoError) as e:
        nlcs.retrieve_dataset(str(not_h5))
    assert one_line(e) == cli_error("retrieve", str(not_h5), "-o", str(tmp_path / "r.h5"))
    with pytest.raises(nlcs.IoError):
        nlcs.read_imat(str(not_h5))
    with pytest.raises(nlcs.IoError):
        nlcs.Pokes(str(not_h5))


def test_bad_options(scene, images):
    with pytest.raises(nlcs.InvalidArgument, match="precision"):
        nlcs.retrieve(scene, images, precision="half")
    with pytest.raises(nlcs.InvalidArgument, match="frames = 0: must be >= 1"):
        nlcs.Simulator(scene, frames=0)
    with pytest.raises(nlcs.InvalidArgument, match="frame 3"):
        nlcs.Simulator(scene, frames=2).frame(3)
    with pytest.raises(ValueError, match="format = 'pdf'"):
        scene.design_report("pdf")
