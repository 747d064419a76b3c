"""Shared set-up of the Python module's tests (run by ctest as python:pytest).

The module comes from PYTHONPATH (the build tree's python/ folder); the CLI
it is compared with from NLCS_BINARY (both set by python/CMakeLists.txt).
Every file goes into pytest's temporary folders; FFTW's wisdom (the timed
plans the retrieval uses) into one of them, shared by the CLI runs and this
process, so that both plan their transforms alike (bit-identical results).
"""
import json
import os
import pathlib
import subprocess

import pytest

import nlcs

SOURCE = pathlib.Path(os.environ.get("NLCS_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
PAPER = SOURCE / "scenes" / "paper-sim-f300.toml"
LOOP_LAB = SOURCE / "scenes" / "loop-lab.toml"

# The paper's scene, coarser where the point is not physics: a 96-sample
# simulator pupil without pixel oversampling and a 128^2 retrieval grid at
# 32 um (the scene's 4.1 mm at half the samples), so that each test takes seconds.
SMALL = {
    "simulation.pupil_samples": 96,
    "simulation.pixel_oversample": 1,
    "retrieval.grid": 128,
    "retrieval.pitch": "32 um",
}
SMALL_SETS = [f"{k}={json.dumps(v)}" for k, v in SMALL.items()]
ITERATIONS = 40  # L-BFGS evaluations per stage: enough to move, few enough to be quick


def cli_binary():
    path = os.environ.get("NLCS_BINARY")
    if not path:
        pytest.skip("NLCS_BINARY is not set (run the suite through ctest)")
    return path


def run_cli(*args, cwd):
    cmd = [cli_binary(), *map(str, args), "--quiet"]
    done = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} exited {done.returncode}: {done.stderr}")
    return done.stdout


@pytest.fixture(scope="session", autouse=True)
def fftw_wisdom(tmp_path_factory):
    path = tmp_path_factory.mktemp("wisdom") / "fftw-wisdom"
    os.environ["NLCS_FFTW_WISDOM"] = str(path)  # the CLI's children
    nlcs.set_fft_wisdom_store(str(path))  # this process (it opened $NLCS_FFTW_WISDOM or ~/.cache's at import)
    return path


@pytest.fixture(scope="session")
def cli_run(tmp_path_factory, fftw_wisdom):
    """`nlcs simulate` (2 frames) and `nlcs retrieve` of frame 1 on the small paper scene."""
    work = tmp_path_factory.mktemp("cli")
    sets = [a for s in SMALL_SETS for a in ("--set", s)]
    run_cli("simulate", PAPER, "-o", "run.h5", "--frames", 2, *sets, cwd=work)
    summary = json.loads(run_cli("retrieve", "run.h5", "-o", "result.h5", "--frame", 1,
                                 "--iterations", ITERATIONS, "--json", cwd=work))
    return {"dir": work, "run": work / "run.h5", "result": work / "result.h5", "summary": summary}
