// The baseline trees: small files laid out as io/dataset.cc, io/pokes.cc and
// io/imat.cc write them (docs/hdf5-schema.md). Each target checks at start
// that its reader accepts the unedited baseline, so a schema change that
// is not mirrored here stops the fuzzer with a message instead of leaving it
// to test only the first refusal.
#include <cmath>
#include <string>
#include <vector>

#include "fuzz/h5_tree.h"

namespace nlcs::fuzz {
namespace {

constexpr const char* kScene = "[source]\nwavelength = \"633 nm\"\n";
constexpr double kPitch = 3.45e-6;

std::vector<double> Ramp(int n, double start, double step) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = start + step * i;
  return v;
}

void Root(Tree& t, const std::string& schema) {
  t.Root()
      .Str("NX_class", "NXroot")
      .Str("default", "entry")
      .Str("nlcs_schema", schema)
      .Int("nlcs_schema_version", 1)
      .Str("creator", "nlcs 0.1.0");
}

void Provenance(Tree& t) {
  t.Group("/entry/provenance", "NXnote")
      .Str("nlcs_version", "0.1.0")
      .Str("git_commit", "0123abc")
      .Str("command_line", "nlcs simulate scene.toml")
      .Str("utc_time", "2026-01-01T00:00:00Z")
      .Int("seed.turbulence.seed", 1)
      .Strs("seed_names", {"turbulence.seed"});
}

void Axes(Tree& t, const std::string& group, int nx, int ny, double pitch) {
  t.Find(group)->Str("signal", "data").Strs("axes", {".", "y", "x"});
  t.Data(group + "/x", DataKind::kFloat64, {static_cast<std::uint64_t>(nx)},
         Ramp(nx, -nx / 2 * pitch, pitch))
      .Str("units", "m");
  t.Data(group + "/y", DataKind::kFloat64, {static_cast<std::uint64_t>(ny)},
         Ramp(ny, -ny / 2 * pitch, pitch))
      .Str("units", "m");
}

void ChannelAttributes(Node& n, int x, double z) {
  n.Dbl("z_m", z)
      .Dbl("physical_length_m", z)
      .Str("regime", "fresnel")
      .Dbls("abcd", {0.6, z, -3.3, 1.0})
      .Ints("roi", {x, 2, 8})
      .Dbl("flux_fraction", 0.5)
      .Dbl("fraunhofer_distance_m", z)
      .Dbl("z_eff_m", z * 1.5)
      .Dbl("S", 1.5);
}

void Detector(Tree& t, int nx, int ny) {
  t.Group("/entry/detector", "NXdetector")
      .Dbl("pixel_pitch_m", kPitch)
      .Ints("size", {nx, ny})
      .Dbl("bias_adu", 100.0)
      .Dbl("gain_e_per_adu", 0.5)
      .Dbl("max_adu", 4095.0);  // stated, so readers need not parse the stored scene
}

}  // namespace

Tree RunFileTree() {
  constexpr int kNx = 24, kNy = 12, kFrames = 2, kPupil = 16;
  Tree t;
  Root(t, "nlcs.run");
  t.Group("/entry", "NXentry")
      .Str("default", "frames")
      .Str("title", "fuzz")
      .Int("num_frames", kFrames);
  t.Group("/entry/frames", "NXdata");
  Axes(t, "/entry/frames", kNx, kNy, kPitch);
  t.Data("/entry/frames/data", DataKind::kFrames16, {kFrames, kNy, kNx}, Ramp(37, 100, 3))
      .Sampling("ADU", kPitch, "detector")
      .Int("noiseless", 0);
  Detector(t, kNx, kNy);
  t.Group("/entry/channels", "NXcollection").Strs("order", {"ch1", "ch2"});
  for (int c = 0; c < 2; ++c) {
    const std::string g = c == 0 ? "/entry/channels/ch1" : "/entry/channels/ch2";
    ChannelAttributes(t.Group(g, "NXdata"), 2 + 12 * c, 0.1 + 0.04 * c);
    Axes(t, g, 8, 8, kPitch);
    ChannelAttributes(t.Data(g + "/data", DataKind::kFrames32, {kFrames, 8, 8}, Ramp(13, 100.5, 7))
                          .Sampling("ADU", kPitch, "detector"),
                      2 + 12 * c, 0.1 + 0.04 * c);
  }
  t.Group("/entry/truth", "NXcollection").Str("description", "simulation truth");
  t.Data("/entry/truth/pupil_phase", DataKind::kFrames64, {kFrames, kPupil, kPupil},
         Ramp(11, -1, 0.2))
      .Sampling("rad", 1e-4, "pupil")
      .Dbl("z_m", 0.0);
  t.Data("/entry/truth/pupil_amplitude", DataKind::kFloat64, {kPupil, kPupil}, {0, 1, 1, 0})
      .Sampling("1", 1e-4, "pupil");
  t.Data("/entry/truth/dm_command", DataKind::kFloat64, {3}, {0, 1e-8, -1e-8}).Str("units", "m");
  t.Data("/entry/truth/dm_surface", DataKind::kFloat64, {kPupil, kPupil}, {0, 1e-8})
      .Sampling("m", 1e-4, "pupil");
  t.Text("/entry/scene", kScene).Str("format", "toml");
  Provenance(t);
  return t;
}

Tree PokeFileTreeV1() {
  constexpr int kNx = 24, kNy = 12, kPokes = 3, kActuators = 3, kCapacity = 64 + 4 * kPokes;
  Tree t;
  Root(t, "nlcs.pokes");
  t.Group("/entry", "NXentry")
      .Str("default", "pokes")
      .Str("title", "fuzz")
      .Str("pattern", "pushpull")
      .Str("source", "simulation")
      .Dbl("amplitude_m", 5e-8)
      .Int("frames_per_poke", 1)
      .Dbl("settle_time_s", 0.0)
      .Int("num_actuators", kActuators)
      .Int("num_planned", kPokes)
      .Int("completed", kPokes)
      .Int("complete", 1);
  t.Group("/entry/pokes", "NXdata");
  Axes(t, "/entry/pokes", kNx, kNy, kPitch);
  t.Data("/entry/pokes/data", DataKind::kFloat32, {kPokes, kNy, kNx}, Ramp(29, 100, 2.5))
      .Sampling("ADU", kPitch, "detector")
      .Str("description", "mean of frames_per_poke detector frames");
  t.Data("/entry/pokes/applied_command", DataKind::kFloat64, {kPokes, kActuators},
         {0, 0, 0, 5e-8, 0, 0, 0, 5e-8, 0})
      .Str("units", "m")
      .Dbl("readback_tolerance_m", 3.5e-9);
  t.FixedStrings("/entry/pokes/utc_time",
                 {"2026-01-01T00:00:00Z", "2026-01-01T00:00:01Z", "2026-01-01T00:00:02Z"});
  t.Group("/entry/plan", "NXcollection");
  t.Data("/entry/plan/commands", DataKind::kFloat64, {kPokes, kActuators},
         {0, 0, 0, 5e-8, 0, 0, 0, 5e-8, 0})
      .Str("units", "m")
      .Dbl("readback_tolerance_m", 3.5e-9);
  t.Data("/entry/plan/patterns", DataKind::kFloat64, {kPokes, kActuators},
         {0, 0, 0, 1, 0, 0, 0, 1, 0})
      .Str("units", "1");
  Detector(t, kNx, kNy);
  t.Group("/entry/channels", "NXcollection").Strs("order", {"ch1", "ch2"});
  for (int c = 0; c < 2; ++c) {
    const std::string g = c == 0 ? "/entry/channels/ch1" : "/entry/channels/ch2";
    Node& group = t.Group(g, "NXdata");
    ChannelAttributes(group, 2 + 12 * c, 0.1 + 0.04 * c);
    Axes(t, g, 8, 8, kPitch);
    ChannelAttributes(t.Data(g + "/data", DataKind::kFloat32, {kPokes, 8, 8}, Ramp(13, 100.5, 7))
                          .Sampling("ADU", kPitch, "detector"),
                      2 + 12 * c, 0.1 + 0.04 * c);
  }
  t.Group("/entry/faults", "NXcollection").Int("num_faults", 1).Int("capacity", kCapacity);
  std::vector<double> none(kCapacity, -1.0);
  std::vector<double> poke = none, attempt = none, recovered = none;
  poke[0] = 1;
  attempt[0] = 1;
  recovered[0] = 1;
  t.Data("/entry/faults/poke", DataKind::kInt64, {kCapacity}, poke);
  t.Data("/entry/faults/attempt", DataKind::kInt64, {kCapacity}, attempt);
  t.Data("/entry/faults/recovered", DataKind::kInt64, {kCapacity}, recovered);
  std::vector<std::string> kinds(kCapacity), messages(kCapacity);
  kinds[0] = "timeout";
  messages[0] = "camera: no frame within 1 s";
  t.FixedStrings("/entry/faults/kind", kinds);
  t.FixedStrings("/entry/faults/message", messages);
  t.Text("/entry/scene", kScene).Str("format", "toml");
  Provenance(t);
  return t;
}

Tree PokeFileTree() {
  // Version 2: the v1 layout with the frames as uint16 sums of one frame
  // (whole frames kept), which is what nlcs acquire --full-frames writes.
  Tree t = PokeFileTreeV1();
  for (Attr& a : t.Root().attrs) {
    if (a.name == "nlcs_schema_version") a.ints = {2};
  }
  t.Find("/entry")->Int("full_frames", 1);
  for (const char* path : {"/entry/pokes/data", "/entry/channels/ch1/data", "/entry/channels/ch2/data"}) {
    Node* d = t.Find(path);
    d->kind = DataKind::kUint16;
    for (double& v : d->values) v = std::floor(v);
    d->Int("frames_summed", 1);
  }
  return t;
}

Tree ImatFileTree() {
  constexpr int kGrid = 8, kActuators = 3, kPlanes = 2;
  constexpr double kGridPitch = 2.5e-4;
  Tree t;
  Root(t, "nlcs.imat");
  t.Group("/entry", "NXentry")
      .Str("default", "phase")
      .Strs("spaces", {"phase", "intensity"})
      .Str("title", "fuzz")
      .Str("input", "pokes.h5")
      .Str("pattern", "pushpull")
      .Dbl("amplitude_m", 5e-8)
      .Int("num_pokes", kActuators + 1)
      .Int("num_actuators", kActuators)
      .Dbl("wavelength_m", 633e-9)
      .Strs("warnings", {"ch1: light leaves the ROI"})
      .Dbl("seconds", 1.5);
  t.Group("/entry/pupil", "NXdata").Str("signal", "mask").Strs("axes", {"y", "x"});
  t.Data("/entry/pupil/x", DataKind::kFloat64, {kGrid}, Ramp(kGrid, -4 * kGridPitch, kGridPitch))
      .Sampling("m", kGridPitch, "pupil");
  t.Data("/entry/pupil/y", DataKind::kFloat64, {kGrid}, Ramp(kGrid, -4 * kGridPitch, kGridPitch))
      .Sampling("m", kGridPitch, "pupil");
  t.Data("/entry/pupil/mask", DataKind::kFloat64, {kGrid, kGrid}, {0, 1, 1, 1, 1, 1, 1, 0})
      .Sampling("1", kGridPitch, "pupil")
      .Dbl("z_m", 0.0);
  t.Group("/entry/actuators", "NXcollection");
  t.Data("/entry/actuators/positions", DataKind::kFloat64, {kActuators, 2},
         {-1e-3, 0, 0, 0, 1e-3, 0})
      .Sampling("m", kGridPitch, "pupil");
  t.Group("/entry/planes", "NXcollection")
      .Strs("order", {"ch1", "ch2"})
      .Dbls("z_eff_m", {0.15, 0.26});
  t.Data("/entry/planes/support", DataKind::kFloat64, {kPlanes, kGrid, kGrid}, {0, 1, 1, 1})
      .Sampling("1", kGridPitch, "free-space planes");
  // Phase space: 48 mask samples; intensity space: 2 planes x 48 support samples.
  for (const auto& [space, n] : {std::pair<std::string, int>{"phase", 48}, {"intensity", 96}}) {
    const std::string g = "/entry/" + space;
    const char* plane = space == "phase" ? "pupil" : "free-space planes";
    const std::string mu = space == "phase" ? "rad" : "1";
    const std::uint64_t m = static_cast<std::uint64_t>(n);
    Node& group = t.Group(g, "NXdata")
                      .Str("signal", "matrix")
                      .Strs("axes", {"measurement", "actuator"})
                      .Str("measurement_units", mu)
                      .Int("num_measurements", n)
                      .Dbl("condition_number", 3.0)
                      .Dbl("fit_residual_rms", 1e-3)
                      .Str("regularization", "threshold")
                      .Dbl("regularization_value", 1e-3)
                      .Int("modes_kept", kActuators);
    if (space == "phase") {
      group.Str("retrieval_algorithm", "lbfgs")
          .Int("flat_iterations", 40)
          .Int("poke_iterations", 20)
          .Dbl("flat_cost", 1e-4)
          .Dbl("worst_poke_cost", 2e-4);
    }
    t.Data(g + "/matrix", DataKind::kFloat64, {m, kActuators}, Ramp(17, -2e6, 3e5))
        .Sampling(mu + "/m", kGridPitch, plane);
    t.Data(g + "/reference", DataKind::kFloat64, {m}, Ramp(5, 0, 0.1))
        .Sampling(mu, kGridPitch, plane);
    t.Data(g + "/singular_values", DataKind::kFloat64, {kActuators}, {3e7, 2e7, 1e7})
        .Sampling(mu + "/m", kGridPitch, plane);
    t.Data(g + "/modes", DataKind::kFloat64, {kActuators, kActuators}, {1, 0, 0, 0})
        .Sampling("1", kGridPitch, plane);
    t.Data(g + "/mode_gains", DataKind::kFloat64, {kActuators}, {3e-8, 5e-8, 1e-7})
        .Sampling("m/" + mu, kGridPitch, plane);
    t.Data(g + "/control", DataKind::kFloat64, {kActuators, m}, Ramp(19, -1e-8, 1e-9))
        .Sampling("m/" + mu, kGridPitch, plane);
  }
  t.Text("/entry/scene", kScene).Str("format", "toml");
  Provenance(t);
  return t;
}

}  // namespace nlcs::fuzz
