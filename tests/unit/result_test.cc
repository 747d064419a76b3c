// Result files (io/result.h): what WriteResult writes, ReadResult reads back, bit for bit.
#include <doctest/doctest.h>

#include "core/error.h"
#include "io/result.h"
#include "test_util.h"

namespace nlcs {
namespace {

RealArray<double> Ramp(const Grid& g, double scale) {
  RealArray<double> a(g.ny, g.nx);
  for (Eigen::Index k = 0; k < a.size(); ++k) a.data()[k] = scale * std::sin(0.37 * static_cast<double>(k));
  return a;
}

TEST_CASE("a result file reads back as it was written") {
  const test::ScratchFolder dir("result");
  ResultRecord r;
  r.scene_name = "s";
  r.scene_toml = "name = \"s\"\n";
  r.input_path = "run.h5";
  r.frame = 3;
  r.grid = Grid::Square(8, 16e-6);
  r.wavelength = 633e-9;
  r.phase_wrapped = Ramp(r.grid, 3.0);
  r.phase_unwrapped = Ramp(r.grid, 7.0);
  r.amplitude = Ramp(r.grid, 1.0).abs();
  r.mask = (r.amplitude > 0.5).cast<double>();
  r.zernike_waves = {0.0, 0.1, -0.2, 1.0 / 3.0};
  r.unwrapper = "reliability sorting";
  r.algorithm = "lbfgs";
  r.termination = "success";
  r.iterations = 42;
  r.initial_cost = 0.5;
  r.final_cost = 1.0 / 7.0;
  r.seconds = 1.25;
  r.cost_history = {0.5, 0.25, 1.0 / 7.0};
  r.plane_names = {"a", "b"};
  r.unusable_pixels = {0, 3};
  r.edge_light = {0.01, 0.2};
  r.warnings = {"channel b: light leaves the ROI"};
  r.residual = Ramp(r.grid, 0.01);
  r.residual_rms_waves = 0.0123;
  r.residual_rms_waves_no_tilt = 0.0101;
  r.provenance = {"0.1.0", "abc", "nlcs retrieve run.h5", "2026-12-22T00:00:00Z", {}};
  const std::string path = dir / "result.h5";
  WriteResult({path, false, {}, "result"}, r);

  const ResultRecord b = ReadResult(path);
  CHECK(b.grid.SameAs(r.grid));
  CHECK((b.phase_unwrapped == r.phase_unwrapped).all());
  CHECK((b.phase_wrapped == r.phase_wrapped).all());
  CHECK((b.amplitude == r.amplitude).all());
  CHECK((b.mask == r.mask).all());
  REQUIRE(b.residual);
  CHECK((*b.residual == *r.residual).all());
  CHECK(b.zernike_waves == r.zernike_waves);
  CHECK(b.cost_history == r.cost_history);
  CHECK(b.unusable_pixels == r.unusable_pixels);
  CHECK(b.edge_light == r.edge_light);
  CHECK(b.plane_names == r.plane_names);
  CHECK(b.warnings == r.warnings);
  CHECK(b.frame == 3);
  CHECK(b.iterations == 42);
  CHECK(b.final_cost == r.final_cost);
  CHECK(b.residual_rms_waves == r.residual_rms_waves);
  CHECK(b.termination == "success");
  CHECK(b.unwrapper == r.unwrapper);
  CHECK(b.scene_toml == r.scene_toml);
  CHECK(b.provenance.command_line == r.provenance.command_line);

  // Without truth there is no residual.
  r.residual.reset();
  r.warnings.clear();
  WriteResult({path, true, {}, "result"}, r);
  const ResultRecord c = ReadResult(path);
  CHECK_FALSE(c.residual);
  CHECK((c.phase_unwrapped == r.phase_unwrapped).all());
}

TEST_CASE("a file that is not a result is refused naming it") {
  const test::ScratchFolder dir("result-bad");
  const std::string path = dir.Write("x.h5", "not HDF5");
  CHECK_THROWS_WITH_AS(ReadResult(path), doctest::Contains(path.c_str()), IoError);
}

}  // namespace
}  // namespace nlcs
