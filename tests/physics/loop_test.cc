// The closed loop on the small lab-like scene (issue 7, item 1): the
// simulator's exact Collins route makes the images, the stretch + free-space
// retrieval measures them, the phase-space control matrix from simulated
// push-pull pokes closes the loop.
#include <doctest/doctest.h>

#include <algorithm>
#include <filesystem>

#include "calib/imat.h"
#include "control/loop.h"
#include "core/error.h"
#include "scene/parse.h"
#include "sim/system.h"

using namespace nlcs;

namespace {

std::string Source(const std::string& relative) {
  return (std::filesystem::path(NLCS_SOURCE_DIR) / relative).string();
}

constexpr int kFrames = 40;

ImatOptions PhaseOnly() {
  ImatOptions o;
  o.intensity = false;
  return o;
}

struct Fixture {
  Scene scene = LoadScene(Source("tests/scenes/loop-small.toml"));
  SystemSimulator sim{scene, kFrames};
  // Noiseless push-pull pokes of 25 nm (the interaction-matrix test's
  // amplitude: 0.5 rad at the poked actuator), phase space only.
  ImatRecord imat = SimulatedPushPullImat(sim, 25e-9, PhaseOnly());
};

std::string Curve(const LoopResult& r) {
  std::string s;
  for (size_t f = 0; f < r.frames.size(); ++f) s += Concat(f % 10 == 0 ? "\n  " : " ", r.frames[f].residual_rms);
  return s;
}

}  // namespace

// What the issue asks (residual 5x below open loop) is for the lab's 12x12 DM.
// This scene's 6x6 DM spans the pupil with 5 pitches, and its fitting error
// (the best any command can do on each frame, computed from the truth) caps
// open / closed at what each draw allows: 9.4 on this seed (frames 10..39:
// 1.02-1.62 rad open loop, 0.12-0.15 rad floor), 3.9 on a weaker draw. So the
// loop is held to that floor, frame by frame and on average, not to a ratio.
TEST_CASE("closed loop on the small scene settles at the DM fitting floor, and too high a gain is caught") {
  Fixture f;
  LoopOptions options;
  options.num_frames = kFrames;
  options.gain = 0.5;
  const LoopResult closed = RunLoop(f.sim, f.imat, options);
  double seconds = 0.0, iterations = 0.0;
  std::string open, floor;
  for (size_t k = 0; k < closed.frames.size(); ++k) {
    seconds += closed.frames[k].seconds;
    iterations += closed.frames[k].iterations;
    open += Concat(k % 10 == 0 ? "\n  " : " ", closed.frames[k].open_loop_rms);
    floor += Concat(k % 10 == 0 ? "\n  " : " ", closed.frames[k].fitting_rms);
  }
  MESSAGE("gain 0.5, delay 1, noisy frames: ", closed.seconds, " s; retrieval ", seconds / kFrames, " s and ",
          iterations / kFrames, " evaluations per frame; residual rad RMS:", Curve(closed));
  MESSAGE("open loop rad RMS:", open);
  MESSAGE("DM fitting floor rad RMS:", floor);
  REQUIRE_FALSE(closed.diverged);
  REQUIRE(closed.frames.size() == static_cast<size_t>(kFrames));

  // Settled from frame 10 on (measured: within 1.2x of the floor from frame
  // 4). What remains above the floor (about 0.09 rad in quadrature) is the
  // one-frame delay against a 0.02 D/frame wind, detector noise and the
  // retrieval's own error (~0.02 rad on this grid, imat_test.cc).
  constexpr int kSettled = 10;
  double open_sum = 0.0, closed_sum = 0.0, worst_to_floor = 0.0;
  for (int k = kSettled; k < kFrames; ++k) {
    const LoopFrame& t = closed.frames[k];
    open_sum += t.open_loop_rms;
    closed_sum += t.residual_rms;
    worst_to_floor = std::max(worst_to_floor, t.residual_rms / t.fitting_rms);
    // 1.6: the measured worst is 1.33 against the piston-free fit; the margin
    // is for another noise draw.
    CHECK_MESSAGE(t.residual_rms < 1.6 * t.fitting_rms, "frame ", k, ": residual ", t.residual_rms,
                  " rad, fitting floor ", t.fitting_rms, " rad");
    CHECK(t.strehl > 0.9);  // exp(-0.3^2): 1.6x the floor (<= 0.15 rad here) is 0.24 rad
  }
  MESSAGE("frames ", kSettled, "..", kFrames - 1, ": open / closed = ", open_sum / closed_sum,
          ", worst residual / floor = ", worst_to_floor);
  // On average within 1.4x of the floor: measured 1.26 on this seed (open /
  // closed 7.4 against the floor's cap of 9.4), 1.15 on the weaker draw of
  // the comment above.
  double floor_sum = 0.0;
  for (int k = kSettled; k < kFrames; ++k) floor_sum += closed.frames[k].fitting_rms;
  MESSAGE("frames ", kSettled, "..", kFrames - 1, ": mean closed / floor = ", closed_sum / floor_sum,
          ", open / floor = ", open_sum / floor_sum);
  CHECK(closed_sum < 1.4 * floor_sum);

  // Gain 2.5 is above the pure integrator's limit of 2 (delay 1): the loop
  // must stop itself and say why, within a few frames (measured: frame 5).
  options.gain = 2.5;
  const LoopResult unstable = RunLoop(f.sim, f.imat, options);
  MESSAGE("gain 2.5: ", unstable.divergence_reason, Curve(unstable));
  CHECK(unstable.diverged);
  CHECK(unstable.diverged_at < 15);
  CHECK(unstable.divergence_reason.find("diverged") != std::string::npos);
  CHECK(unstable.commands.rows() == unstable.diverged_at + 1);

  // The delay: with the correction one frame later (delay 2) the integrator's
  // limit falls from gain 2 to gain 1 (roots of z^2 - z + g). Gain 1.5 is
  // stable at delay 1 (root -0.5) and grows by |z| = 1.22 per frame at delay 2.
  options.gain = 1.5;
  options.num_frames = 20;
  const LoopResult fast = RunLoop(f.sim, f.imat, options);
  MESSAGE("gain 1.5, delay 1:", Curve(fast));
  CHECK_FALSE(fast.diverged);
  options.delay = 2;
  const LoopResult late = RunLoop(f.sim, f.imat, options);
  MESSAGE("gain 1.5, delay 2: ", late.divergence_reason, Curve(late));
  CHECK(late.diverged);
}

TEST_CASE("loop options are validated with the field in the message") {
  LoopOptions o;
  o.gain = -1.0;
  CHECK_THROWS_WITH_AS(o.Validate(), doctest::Contains("loop.gain = -1"), InvalidArgument);
  o = {};
  o.delay = 0;
  CHECK_THROWS_WITH_AS(o.Validate(), doctest::Contains("loop.delay = 0"), InvalidArgument);
  o = {};
  o.leak = 1.0;
  CHECK_THROWS_WITH_AS(o.Validate(), doctest::Contains("loop.leak = 1"), InvalidArgument);
}

// Issue 7, item 1 on the lab-like scene (scenes/loop-lab.toml): the
// 12x12 DM (140 actuators), the binned camera and the real-time path (128^2,
// float GS). The loop runs 10 warm-started iterations per frame: at 5 the
// retrieval lags the residual by more than a frame (a sensor with memory),
// which lowers the stable gain to ~0.3, and at the gains that stay stable
// the loop is too slow for the wind (measured on the scene's earlier draw,
// whose open loop was 0.97 rad against this one's 1.23: at gain 0.2, open /
// closed 4.8 at 5 and at 10 iterations; at gain 0.35, 3.6 at 5, unsettled,
// and 6.5 at 10; on this draw 7.7 at 10).
TEST_CASE("lab-like closed loop with the real-time path falls 5x below the open loop, and too high a gain is caught") {
  // 60 frames: four 10-frame windows after settling (two under the
  // sanitizers, which check memory, not statistics).
#ifdef NLCS_SANITIZED
  constexpr int kLabFrames = 40;
#else
  constexpr int kLabFrames = 60;
#endif
  const Scene scene = LoadScene(Source("scenes/loop-lab.toml"));
  const SystemSimulator sim(scene, kLabFrames);
  RealtimeOptions realtime;
  realtime.iterations = 10;
  ImatOptions imat;
  imat.poke_iterations = 50;  // from the flat's solution: a converged response to a 25 nm poke
  const std::unique_ptr<LoopSensor> sensor = RealtimeLoopSensor(sim, realtime, 25e-9, imat);
  MESSAGE("real-time imat: ", sensor->imat().phase->modes_kept, " modes kept, condition ",
          sensor->imat().phase->condition_number, ", fit residual ", sensor->imat().phase->fit_residual_rms,
          " rad, ", sensor->imat().seconds, " s");
  LoopOptions options;
  options.num_frames = kLabFrames;
  options.gain = 0.35;
  const LoopResult closed = RunLoop(sim, *sensor, options);
  std::string open, floor;
  double seconds = 0.0;
  for (size_t k = 0; k < closed.frames.size(); ++k) {
    open += Concat(k % 10 == 0 ? "\n  " : " ", closed.frames[k].open_loop_rms);
    floor += Concat(k % 10 == 0 ? "\n  " : " ", closed.frames[k].fitting_rms);
    seconds += closed.frames[k].seconds;
  }
  MESSAGE("gain 0.35, delay 1, noisy frames, ", seconds / kLabFrames * 1e3, " ms per reconstruction: residual rad RMS:",
          Curve(closed));
  MESSAGE("open loop rad RMS:", open);
  MESSAGE("DM fitting floor rad RMS:", floor);
  REQUIRE_FALSE(closed.diverged);
  // Settled by frame 20 (measured: within 10 frames). "Stays there": every
  // 10-frame window from then on is 5x below the open loop, not just the mean.
  constexpr int kSettled = 20;
  double open_sum = 0.0, closed_sum = 0.0, floor_sum = 0.0, worst_window = 1e9;
  for (int from = kSettled; from < kLabFrames; from += 10) {
    double o = 0.0, c = 0.0;
    for (int k = from; k < from + 10; ++k) {
      o += closed.frames[k].open_loop_rms;
      c += closed.frames[k].residual_rms;
      floor_sum += closed.frames[k].fitting_rms;
    }
    open_sum += o;
    closed_sum += c;
    worst_window = std::min(worst_window, o / c);
    CHECK_MESSAGE(o / c >= 5.0, "frames ", from, "..", from + 9, ": open / closed = ", o / c);
  }
  MESSAGE("frames ", kSettled, "..", kLabFrames - 1, ": open / closed = ", open_sum / closed_sum,
          " (worst 10-frame window ", worst_window, "); closed / fitting floor = ", closed_sum / floor_sum);

  // Gain 2.5 is above the limit of 2 even for a memoryless sensor at delay
  // 1: stopped and reported within a few frames. (Gain 1 is marginal here:
  // it ran away in one process and held 0.38 rad in another, the FFTW plans
  // measured per process changing the rounding.)
  options.gain = 2.5;
  options.num_frames = 30;
  const LoopResult unstable = RunLoop(sim, *sensor, options);
  MESSAGE("gain 2.5: ", unstable.divergence_reason, Curve(unstable));
  CHECK(unstable.diverged);
  CHECK(unstable.divergence_reason.find("diverged") != std::string::npos);
}
