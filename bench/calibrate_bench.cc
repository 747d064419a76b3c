// Time of a calibration fit (calib/fit.h), beside its unit of work measured
// in the same process: one model evaluation (the simulator's flat + pokes).
//  1. tests/scenes/calib-small.toml: a whole fit, as the tests run it.
//  2. scenes/lab-f500.toml (140 actuators, 487-pixel ROIs): one model
//     evaluation at the scene's sampling and at a reduced model sampling, and
//     a fit with the reduced model under a capped budget.
// A plain timed program: one lab measurement takes minutes (--lab-full: the
// default budgets, tens of minutes; --small-only: the first part). Prints;
// asserts nothing.
#include <chrono>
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
  const std::string mode = argc > 1 ? argv[1] : "";
  const bool lab = mode != "--small-only";
  const bool lab_full = mode == "--lab-full";  // the default fit budgets at the lab scene
  const std::filesystem::path src(NLCS_SOURCE_DIR);
  {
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
    const Scene nominal = LoadScene((src / "scenes/lab-f500.toml").string());
    Scene truth = Perturbed(nominal);
    truth.dm.shape.clear();  // pokes about a flat DM
    std::vector<Roi> rois;
    const auto simulate = Clock::now();
    const PokeSet pokes = Pokes(truth, {40, 55, 70, 85}, &rois);
    std::printf("lab-f500: simulating the flat + 8 pokes (scene sampling) took %.1f s\n",
                Seconds(simulate));
    Scene model = nominal;
    model.dm.shape.clear();
    const double full = ModelSeconds(model, pokes, 1);
    model.simulation.pupil_samples = 128;
    model.simulation.pixel_oversample = 1;
    const double reduced = ModelSeconds(model, pokes, 1);
    std::printf("lab-f500: one model evaluation (flat + 8 pokes, 4 channels of %d px): %.2f s at "
                "the scene's sampling (%d-sample pupil, %dx oversampling), %.2f s at 128 "
                "samples / 1x\n",
                rois[0].size, full, nominal.simulation.pupil_samples,
                nominal.simulation.pixel_oversample, reduced);
    CalibrationFitOptions o;
    o.frames_per_poke = 4;
    o.model_pupil_samples = 128;
    o.model_oversample = 1;
    if (!lab_full) {
      o.global_evaluations = 40;
      o.local_evaluations = 80;
    }
    const auto start = Clock::now();
    const CalibrationSummary s = FitCalibration(nominal, pokes, rois, o);
    const double t = Seconds(start);
    std::printf("lab-f500: fit with the reduced model, budget %d + %d: %.1f s (%d global + %d "
                "local evaluations + Jacobian); fit / evaluation = %.0f; f error %.4f %%; "
                "reduced chi2 %.3f (the reduced model's sampling error, not noise)\n",
                o.global_evaluations, o.local_evaluations, t, s.global_evaluations,
                s.local_evaluations, t / reduced,
                100 * (s.Get("focal_length").value / *truth.lens.focal_length - 1),
                s.reduced_chi2);
    for (size_t c = 0; c < truth.calibration.z_offset.size(); ++c) {
      const FitParameter& z = s.Get("z_offset[" + std::to_string(c + 1) + "]");
      std::printf("lab-f500: %s error %+.1f um, 3 sigma %.1f um\n", z.name.c_str(),
                  1e6 * (z.value - truth.calibration.z_offset[c]), 3e6 * z.sigma);
    }
    std::printf("lab-f500: f 3 sigma %.4f %%; fit seconds (summary) %.1f\n",
                300 * s.Get("focal_length").sigma / *truth.lens.focal_length, s.seconds);
  }
  return 0;
}
