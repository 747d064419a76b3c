// Time of a calibration fit (calib/fit.h), beside its unit of work measured
// in the same process: one model evaluation (the simulator's flat + pokes).
//  1. tests/scenes/calib-small.toml: a whole fit, as the tests run it.
//  2. scenes/lab-f500.toml (140 actuators, 870-pixel ROIs, coma on the DM):
//     one model evaluation on the binned ROIs the fit uses (--lab-full: and
//     on the camera's pixels, as the fit did before, the ratio printed), then
//     a whole fit with the default options against a perturbed truth.
// A plain timed program: the lab part takes minutes (--small-only: the first
// part, --lab-only the second). Prints; asserts nothing.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "calib/fit.h"
#include "calib/simulated_pokes.h"
#include "scene/parse.h"
#include "sim/system.h"

namespace {

using namespace nlcs;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Noisy push-pull pokes of `actuators` (mean of 4 frames), as the tests make them.
PokeSet Pokes(const Scene& truth, const std::vector<int>& actuators, std::vector<Roi>* rois) {
  const SystemSimulator sim(truth, 1);
  rois->clear();
  for (const ChannelLayout& ch : sim.layout().channels) rois->push_back(ch.roi);
  return SimulatePokes(sim, PushPullPatterns(sim.dm()->num_actuators(), actuators), 100e-9, "pushpull", {4, 1});
}

// One model evaluation: what the fit pays per chi^2 (simulator set-up + all pokes).
double ModelSeconds(const Scene& scene, const PokeSet& pokes, int repeats) {
  const auto start = Clock::now();
  for (int r = 0; r < repeats; ++r) {
    const SystemSimulator sim(scene, 1);
    for (Eigen::Index p = 0; p < pokes.commands.rows(); ++p) {
      volatile double sink = sim.ChannelElectrons(sim.DmPhaseOf(pokes.commands.row(p).transpose()))[0](0, 0);
      (void)sink;
    }
  }
  return Seconds(start) / repeats;
}

Scene Perturbed(const Scene& nominal) {
  Scene truth = nominal;
  truth.lens.focal_length = *nominal.lens.focal_length * 1.01;
  truth.calibration.z_offset = {2e-3, -1e-3, 3e-3, -2e-3};
  truth.dm.registration.shift_x = 0.2;
  truth.dm.registration.rotation = 0.01;
  return truth;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // each figure as it is measured
  const std::string mode = argc > 1 ? argv[1] : "";
  const bool lab = mode != "--small-only";
  const bool lab_full = mode == "--lab-full";  // also the unbinned evaluation (~40 s), the baseline
  const bool small = mode != "--lab-only";  // --lab-only: the lab part alone
  const std::filesystem::path src(NLCS_SOURCE_DIR);
  if (small) {
    const Scene nominal = LoadScene((src / "tests/scenes/calib-small.toml").string());
    const Scene truth = Perturbed(nominal);
    std::vector<Roi> rois;
    const PokeSet pokes = Pokes(truth, {7, 10, 14, 17}, &rois);
    Scene model = nominal;
    model.dm.shape.clear();
    const double eval = ModelSeconds(model, pokes, 5);
    CalibrationFitOptions o;
    o.frames_per_poke = 4;
    const auto start = Clock::now();
    const CalibrationSummary s = FitCalibration(nominal, pokes, rois, o);
    const double t = Seconds(start);
    std::printf("calib-small (32 actuators, 90-px ROIs, 64-sample pupil): fit %.1f s (%d global + "
                "%d local evaluations + Jacobian); one model evaluation (flat + 8 pokes) %.3f s; "
                "fit / evaluation = %.0f; f error %.5f %%; reduced chi2 %.4f\n",
                t, s.global_evaluations, s.local_evaluations, eval, t / eval,
                100 * (s.Get("focal_length").value / *truth.lens.focal_length - 1),
                s.reduced_chi2);
  }
  if (!lab) return 0;
  {
    // The lab scene as acquired: the coma on the DM, pokes about it.
    const Scene nominal = LoadScene((src / "scenes/lab-f500.toml").string());
    const Scene truth = Perturbed(nominal);
    std::vector<Roi> rois;
    const auto simulate = Clock::now();
    const PokeSet pokes = Pokes(truth, {40, 55, 70, 85}, &rois);
    std::printf("lab-f500: simulating the flat + 8 pokes (scene sampling) took %.1f s\n",
                Seconds(simulate));
    CalibrationFitOptions o;
    o.frames_per_poke = 4;
    const int b = CalibrationBinning(nominal, rois, o);
    // The fit's unit of work before (the camera's pixels) and now (b x b binned).
    Scene model = nominal;
    model.dm.shape.clear();
    // The model the fit runs: binned, at the fit's pupil samples.
    const Scene binned = CalibrationBinnedScene(CalibrationModelScene(nominal, rois, o), b);
    const double after = ModelSeconds(binned, pokes, 2);
    std::printf("lab-f500: one model evaluation as the fit runs it (flat + 8 pokes, 4 channels, "
                "binned %dx%d to %d px, %d-sample pupil, %dx oversampling): %.2f s\n",
                b, b, rois[0].size / b, binned.simulation.pupil_samples,
                nominal.simulation.pixel_oversample, after);
    if (lab_full) {
      const double before = ModelSeconds(model, pokes, 1);
      std::printf("lab-f500: the same before (%d-px ROIs, %d-sample pupil, the scene's "
                  "sampling): %.2f s; ratio before / after %.1f\n",
                  rois[0].size, nominal.simulation.pupil_samples, before, before / after);
    }
    const auto start = Clock::now();
    o.progress = [&](const Progress& p) {  // a line every 25 evaluations, to follow a long run
      if (p.done % 25 == 0) {
        std::fprintf(stderr, "%s %ld/%ld %s, %.0f s\n", p.stage.c_str(), p.done, p.total,
                     p.detail.c_str(), Seconds(start));
      }
    };
    const CalibrationSummary s = FitCalibration(nominal, pokes, rois, o);
    const double t = Seconds(start);
    std::printf("lab-f500: fit, default options (binning %d, %d threads): %.1f s (%d global + %d "
                "local evaluations + Jacobian); fit / evaluation = %.0f; f error %.4f %% (3 sigma "
                "%.4f %%); chi2/dof nominal %.4g -> fitted %.4f\n",
                s.binning, o.threads, t, s.global_evaluations, s.local_evaluations, t / after,
                100 * (s.Get("focal_length").value / *truth.lens.focal_length - 1),
                300 * s.Get("focal_length").sigma / *truth.lens.focal_length,
                s.initial_reduced_chi2, s.reduced_chi2);
    for (size_t c = 0; c < truth.calibration.z_offset.size(); ++c) {
      const FitParameter& z = s.Get("z_offset[" + std::to_string(c + 1) + "]");
      std::printf("lab-f500: %s error %+.1f um, 3 sigma %.1f um\n", z.name.c_str(),
                  1e6 * (z.value - truth.calibration.z_offset[c]), 3e6 * z.sigma);
    }
    std::printf("lab-f500: dm shift error %.4f pitch, rotation error %.4f deg\n",
                std::hypot(s.Get("dm.shift_x").value - truth.dm.registration.shift_x,
                           s.Get("dm.shift_y").value - truth.dm.registration.shift_y),
                (s.Get("dm.rotation").value - truth.dm.registration.rotation) * 180 / M_PI);
    std::printf("%s", CalibrationReport(s).c_str());
  }
  return 0;
}
