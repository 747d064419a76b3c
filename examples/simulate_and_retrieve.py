#!/usr/bin/python3
"""Simulate the paper's scene, retrieve its wavefront, and plot it.

Simulates one noisy frame of scenes/paper-sim-f300.toml (turbulence, the four
channels through the f = 300 mm lens, detector noise), retrieves the pupil
phase from the four ROI images through the scene's sensor (as `nlcs
retrieve` does), and draws the measured planes, the truth, the retrieved
phase and their difference, axes in mm, truth and retrieval on one colour
scale, into a PNG.

  PYTHONPATH=build/python /usr/bin/python3 examples/simulate_and_retrieve.py [OUT.png] [--set key=value ...]

About 10 s on a 2-core VM at the scene's full size (5 s of it the
retrieval); it prints the residual against the truth (0.0121 waves RMS).
"""
import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")  # files only, no display needed
import matplotlib.pyplot as plt
import numpy as np

import nlcs

SCENE = pathlib.Path(__file__).resolve().parent.parent / "scenes" / "paper-sim-f300.toml"


def mm(extent):
    return [v * 1e3 for v in extent]


def main():
    parser = argparse.ArgumentParser(description="simulate, retrieve and plot the paper's scene")
    parser.add_argument("output", nargs="?", default="simulate_and_retrieve.png")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key")
    args = parser.parse_args()

    scene = nlcs.Scene.load(str(SCENE), overrides=args.set)
    frame = nlcs.simulate(scene)[0]
    stages = []

    def progress(p):  # one line per stage of the solver
        if not stages or stages[-1] != p.stage:
            stages.append(p.stage)
            print(p.stage, flush=True)

    result = nlcs.retrieve(scene, frame.channels, truth=frame.truth, progress=progress)
    print(f"retrieved with {result.summary['algorithm']}: {result.iterations} evaluations in "
          f"{result.seconds:.1f} s ({result.termination}); residual {result.residual_rms_waves:.4f} waves RMS")

    # The truth on its own pupil grid, piston removed inside the pupil; the
    # retrieval on the retrieval grid: two grids, one axis in mm.
    pupil = nlcs.Simulator(scene).pupil.data > 0
    truth = np.where(pupil, frame.truth.data - frame.truth.data[pupil].mean(), np.nan)
    mask = result.mask.data > 0.5
    retrieved = np.where(mask, result.phase.data, np.nan)
    residual = np.where(mask, result.residual.data, np.nan)
    limit = np.nanmax(np.abs(np.concatenate([truth[pupil], retrieved[mask]])))
    worst = np.nanmax(np.abs(residual))
    beam_mm = 0.55e3 * scene.beam_diameter  # half the beam and a margin, mm

    fig, axes = plt.subplots(2, 4, figsize=(16, 8), constrained_layout=True)
    for ax, image in zip(axes[0], frame.channels):
        shown = ax.imshow(image.data, origin="lower", extent=mm(image.extent), cmap="gray")
        ax.set_title(f"measured {image.plane} ({image.units})")
        fig.colorbar(shown, ax=ax, shrink=0.8)
    panels = [(truth, frame.truth, "truth (rad, piston removed)", -limit, limit, "viridis"),
              (retrieved, result.phase, "retrieved (rad)", -limit, limit, "viridis"),
              (residual, result.residual,
               f"residual {result.residual_rms_waves:.4f} waves RMS (rad)", -worst, worst, "RdBu_r")]
    for ax, (data, image, title, low, high, cmap) in zip(axes[1], panels):
        shown = ax.imshow(data, origin="lower", extent=mm(image.extent), vmin=low, vmax=high, cmap=cmap)
        ax.set_title(title)
        ax.set_xlim(-beam_mm, beam_mm)
        ax.set_ylim(-beam_mm, beam_mm)
        fig.colorbar(shown, ax=ax, shrink=0.8)
    z = result.zernike
    axes[1][3].bar(np.arange(2, 12), z[1:11])
    axes[1][3].set_title("Zernike Z2..Z11 (Noll, waves RMS)")
    axes[1][3].set_xlabel("Noll index")
    for ax in list(axes[0]) + list(axes[1][:3]):
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
    fig.suptitle(f"{scene.name}: simulated with nlcs.simulate, retrieved with nlcs.retrieve")
    fig.savefig(args.output, dpi=80)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
