"""The real-time reconstructor (GIL released, no allocation with out=) and
progress callbacks (a callback's exception and Ctrl-C stop a long call)."""
import os
import signal
import threading
import time

import numpy as np
import pytest

import nlcs
from conftest import LOOP_LAB, PAPER, SMALL


@pytest.fixture(scope="module")
def lab():
    scene = nlcs.Scene.load(str(LOOP_LAB))
    frames = nlcs.simulate(scene, frames=3)
    return scene, frames


def test_realtime_frames(lab):
    scene, frames = lab
    rt = nlcs.Realtime(scene, fft="estimate")
    assert rt.grid.nx == 128 and len(rt.roi_sizes) == 4
    first = rt.reconstruct([im.data for im in frames[0].channels])
    assert first.dtype == np.float32 and first.shape == rt.pupil_samples.shape and np.isfinite(first).all()
    assert rt.last_iterations == 200  # cold
    out = np.empty_like(first)
    assert rt.reconstruct([im.data for im in frames[1].channels], out=out) is out
    assert rt.last_iterations == 5  # warm
    # float32 images give what float64 ones rounded to float32 give (the path is float).
    a, b = nlcs.Realtime(scene, fft="estimate"), nlcs.Realtime(scene, fft="estimate")
    images32 = [im.data.astype(np.float32) for im in frames[2].channels]
    np.testing.assert_array_equal(a.reconstruct(images32), b.reconstruct([i.astype(np.float64) for i in images32]))
    image = rt.phase_image(out)
    assert image.shape == (128, 128) and image.data.flat[rt.pupil_samples[0]] == out[0]
    # A frame without light gives None and resets (the next frame is cold).
    assert rt.reconstruct([np.zeros_like(im.data) for im in frames[0].channels]) is None
    rt.reconstruct([im.data for im in frames[0].channels])
    assert rt.last_iterations == 200


def test_realtime_bad_input(lab):
    scene, frames = lab
    rt = nlcs.Realtime(scene, fft="estimate")
    images = [im.data for im in frames[0].channels]
    with pytest.raises(ValueError, match="mixed float32 and float64"):
        rt.reconstruct([images[0].astype(np.float32)] + images[1:])
    with pytest.raises(ValueError, match=r"out: expected a C-contiguous float32 array of shape"):
        rt.reconstruct(images, out=np.empty(3, np.float32))
    with pytest.raises(ValueError, match=r"images\[3\] \(channel .*\): expected"):
        rt.reconstruct(images[:3] + [images[3][:, :-1]])
    with pytest.raises(nlcs.InvalidArgument, match="iterations = 0"):
        nlcs.Realtime(scene, iterations=0)


def test_realtime_releases_the_gil(lab):
    scene, frames = lab
    rt = nlcs.Realtime(scene, cold_iterations=3000, fft="estimate")
    images = [im.data for im in frames[0].channels]
    ticks = 0
    worker = threading.Thread(target=rt.reconstruct, args=(images,))
    start = time.perf_counter()
    worker.start()
    time.sleep(0.02)
    # Meanwhile the object refuses a second call instead of racing on its workspace.
    with pytest.raises(ValueError, match="already running in another thread"):
        rt.reconstruct(images)
    while worker.is_alive():
        ticks += 1
        time.sleep(0.001)
    worker.join()
    # With the GIL held for the whole call this thread could not run at all while it lasts.
    assert time.perf_counter() - start > 0.1 and ticks > 20, (ticks, time.perf_counter() - start)


def test_progress_callback_and_its_exception():
    scene = nlcs.Scene.load(str(PAPER), overrides=SMALL)
    images = [im.data for im in nlcs.simulate(scene)[0].channels]
    seen = []
    nlcs.retrieve(scene, images, iterations=10, progress=seen.append)
    assert seen and all(isinstance(p, nlcs.Progress) for p in seen)
    assert {p.stage for p in seen} >= {"retrieve: lbfgs stage 1/4", "retrieve: lbfgs stage 4/4"}

    class Stop(Exception):
        pass

    calls = []

    def stop_at_five(p):
        calls.append(p)
        if len(calls) == 5:
            raise Stop("enough")

    with pytest.raises(Stop, match="enough"):
        nlcs.retrieve(scene, images, iterations=200, progress=stop_at_five)
    assert len(calls) == 5


def test_ctrl_c_stops_a_long_call():
    # The stages run out (no convergence rule, which ends them in tens of evaluations).
    scene = nlcs.Scene.load(str(PAPER), overrides={**SMALL, "retrieval.stage_tolerance": 0,
                                                   "retrieval.final_stage_tolerance": 0})
    images = [im.data for im in nlcs.simulate(scene)[0].channels]
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            # About two minutes of L-BFGS (1e5 evaluations a stage) unless interrupted.
            nlcs.retrieve(scene, images, iterations=100000)
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 10
