// `nlcs design --optimize` writes the user's scene back with only the
// optimised splitter keys (and --set) changed (design/optimize.h,
// scene/text_edit.h): comments and the include stay, the text reads back.
#include <doctest/doctest.h>

#include <algorithm>
#include <string>

#include "core/files.h"
#include "design/optimize.h"
#include "scene/parse.h"
#include "test_util.h"

namespace nlcs {
namespace {

TEST_CASE("OptimizedSceneText keeps comments and include, changes only the optimised keys") {
  const std::string dir = std::string(NLCS_SOURCE_DIR) + "/scenes";
  const std::string path = dir + "/compact-2in.toml";
  const std::string original = test::ReadText(path);
  REQUIRE(!original.empty());
  Scene optimised = LoadScene(path, {}, RoiRule::kReport);
  optimised.splitter.glass_index = 1.6;
  std::fill(optimised.splitter.cube_sizes.begin(), optimised.splitter.cube_sizes.end(), 2.5e-3);
  optimised.splitter.lens_to_first_cube = 20.125e-3;
  for (double& g : optimised.splitter.gaps) g = 3.75e-3;
  optimised.splitter.detector_gap = 0.8e-3;
  const std::string text =
      OptimizedSceneText(original, path, dir, dir, {"detector.roi_margin=1.4", "lens.focal_length=60mm"}, optimised);

  // The include and the comments, line for line.
  CHECK(text.find("include = [\"common/paper.toml\"] # source, telescope, seeing, camera, retrieval; keys below win\n") !=
        std::string::npos);
  CHECK(text.find("# A four-channel cube cascade that fits in a 2-inch (50.8 mm) lens mount:\n") == 0);
  CHECK(text.find("# Air after cubes 1 and 2") != std::string::npos);
  // Each value replaced in place, its comment kept.
  CHECK(text.find("cube_size = \"0.0025 m\"              # edge of each of the 3 cubes\n") != std::string::npos);
  CHECK(text.find("glass_index = 1.6") != std::string::npos);
  CHECK(text.find("detector_gap = \"0.0008 m\"           # air from the cube faces to the detector\n") !=
        std::string::npos);
  CHECK(text.find("gaps = [\"0.00375 m\", \"0.00375 m\", \"0.00375 m\"]\n") != std::string::npos);
  // --set values as the scene reader took them (a bare 60mm is a string, written as a TOML literal).
  CHECK(text.find("roi_margin = 1.4                # ROI side") != std::string::npos);
  CHECK(text.find("focal_length = '60mm'          # focal length of a thin lens") != std::string::npos);
  // Nothing else changed: as many lines as before.
  CHECK(std::count(text.begin(), text.end(), '\n') == std::count(original.begin(), original.end(), '\n'));

  const Scene back = ParseSceneText(text, path, {}, dir, RoiRule::kReport);
  CHECK(back.splitter.glass_index == 1.6);
  CHECK(back.splitter.cube_sizes == optimised.splitter.cube_sizes);
  CHECK(back.splitter.gaps == optimised.splitter.gaps);
  CHECK(back.splitter.detector_gap == optimised.splitter.detector_gap);
  CHECK(back.splitter.lens_to_first_cube == optimised.splitter.lens_to_first_cube);
  CHECK(back.detector.roi_margin == 1.4);
}

TEST_CASE("OptimizedSceneText rewrites a relative include for the output's folder") {
  const std::string dir = std::string(NLCS_SOURCE_DIR) + "/tests/scenes";
  const std::string path = dir + "/compact-poor.toml";
  const Scene scene = LoadScene(path, {}, RoiRule::kReport);
  test::ScratchFolder out("optimize-text");
  const std::string text = OptimizedSceneText(test::ReadText(path), path, dir, out.path.string(), {}, scene);
  CHECK(text.find("include = [\"../../scenes/compact-2in.toml\"]") == std::string::npos);
  CHECK(text.find("compact-2in.toml']") != std::string::npos);
  CHECK(text.find("# A deliberately poor compact cascade") == 0);
  // It loads from where it is written, with the same splitter.
  const Scene back = LoadScene(out.Write("opt.toml", text), {}, RoiRule::kReport);
  CHECK(back.splitter.gaps == scene.splitter.gaps);
  CHECK(back.lens.focal_length == scene.lens.focal_length);
}

TEST_CASE("a margin within the optimiser's tolerance below 0 is met") {
  CHECK(ConstraintMargin{"z", -1.4e-16, "mm"}.met());
  CHECK(ConstraintMargin{"z", 0.0, "mm"}.met());
  CHECK_FALSE(ConstraintMargin{"z", -1e-3, "mm"}.met());
}

}  // namespace
}  // namespace nlcs
