#!/usr/bin/python3
"""The real-time path from Python against the C++ figure (issue 18, item 2).

Times nlcs.Realtime.reconstruct (warm-started frames, 5 GS iterations on the
lab-like loop scene's 128^2 float grid, PATIENT FFT plans, float32 ROI images
read in place, the phase written into a preallocated `out`) per call, then
runs bench_realtime, the C++ program that times RealtimeRetrieval::Reconstruct
on the same scene, grid, iterations and plans, and prints the ratio of the
two per-call medians. It measures and never asserts (STYLE.md habit 14).

The two calls differ in what they include: Python's has the argument
checks, the dtype / shape / contiguity check of each image and the
conversion to electrons above dark (RealtimeInput::Convert); the C++ one has
the control-matrix product dc = C y (actuators x pupil samples). Frames
differ (noise drawn by the simulator's own generator here, by the bench's
seed 7 there) but are the same turbulence: the time does not depend on them.

  PYTHONPATH=build/python /usr/bin/python3 bench/realtime_python.py [CALLS=1000] [--cxx build/bench/bench_realtime]
"""
import argparse
import os
import pathlib
import re
import subprocess
import sys
import time

import numpy as np

import nlcs

HERE = pathlib.Path(__file__).resolve().parent
SCENE = HERE.parent / "scenes" / "loop-lab.toml"


def python_per_call(calls, iterations):
    scene = nlcs.Scene.load(str(SCENE))
    frames = nlcs.simulate(scene, frames=20)
    images = [[np.ascontiguousarray(im.data, dtype=np.float32) for im in f.channels] for f in frames]
    rt = nlcs.Realtime(scene, iterations=iterations)
    out = np.empty(rt.pupil_samples.shape, np.float32)
    rt.reconstruct(images[0], out=out)  # cold, untimed
    for k in range(50):  # warm-up: caches, branch predictors, the CPU's clock
        rt.reconstruct(images[1 + k % 19], out=out)
    times = np.empty(calls)
    for k in range(calls):
        frame = images[1 + k % 19]
        t = time.perf_counter()
        rt.reconstruct(frame, out=out)
        times[k] = time.perf_counter() - t
    return times, rt.grid, rt.roi_sizes


def cxx_per_call(binary, iterations, frames):
    text = subprocess.run([binary, str(iterations), str(frames)], capture_output=True, text=True, check=True).stdout
    line = next(l for l in text.splitlines() if l.startswith("1 thread"))
    p50 = float(re.search(r"p50\s+([0-9.]+) ms", line).group(1)) * 1e-3
    machine = text.splitlines()[0]
    return p50, line, machine


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("calls", nargs="?", type=int, default=1000)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--cxx", default=str(HERE.parent / "build" / "bench" / "bench_realtime"))
    args = parser.parse_args()
    times, grid, rois = python_per_call(args.calls, args.iterations)
    py_p50 = float(np.median(times))
    print(f"python: nlcs.Realtime.reconstruct on {grid.nx}x{grid.ny}, ROIs {rois}, {args.iterations} GS "
          f"iterations: {args.calls} calls, p50 {py_p50 * 1e3:.3f} ms, mean {times.mean() * 1e3:.3f} ms, "
          f"p99 {np.percentile(times, 99) * 1e3:.3f} ms")
    if not os.access(args.cxx, os.X_OK):
        print(f"{args.cxx}: not built (cmake --build build --target bench_realtime); no C++ figure", file=sys.stderr)
        return 1
    cxx_p50, line, machine = cxx_per_call(args.cxx, args.iterations, max(args.calls, 20))
    print(f"c++:    {line.strip()}")
    print(machine)
    print(f"python p50 / c++ p50 = {py_p50 / cxx_p50:.3f} ({(py_p50 / cxx_p50 - 1) * 100:+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
