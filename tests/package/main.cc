// A program outside nlcs, built against the installed package
// (tests/cli/package.sh): it loads a scene from the package's share folder,
// derives the channels and prints z_eff and S of each; given an output path,
// it simulates one small noiseless frame into a run file there.
//
// usage: nlcs_consumer SCENE_NAME [RUN.h5]   (SCENE_NAME under the installed scenes)
#include <cstdio>
#include <exception>
#include <string>

#include "core/files.h"
#include "pipeline/simulate.h"
#include "scene/layout.h"
#include "scene/parse.h"

#ifndef NLCS_SCENES_DIR  // from find_package(nlcs) or `pkg-config --variable=scenesdir nlcs`
#error "compile with -DNLCS_SCENES_DIR=\"the installed scenes folder\""
#endif
#ifndef NLCS_PACKAGE_VERSION
#error "compile with -DNLCS_PACKAGE_VERSION=\"the installed nlcs version\""
#endif

int main(int argc, char** argv) {
  if (argc != 2 && argc != 3) {
    std::fprintf(stderr, "usage: %s SCENE_NAME [RUN.h5]\n", argv[0]);
    return 2;
  }
  try {
    const std::string path = std::string(NLCS_SCENES_DIR) + "/" + argv[1];
    // Coarse sampling: the program shows the library works, not the physics.
    const nlcs::Scene scene =
        nlcs::LoadScene(path, {"simulation.pupil_samples=96", "simulation.pixel_oversample=1"});
    const nlcs::SensorLayout layout = nlcs::DeriveLayout(scene);
    std::printf("nlcs %s, %s: %zu channels\n", NLCS_PACKAGE_VERSION, argv[1], layout.channels.size());
    for (const nlcs::ChannelLayout& channel : layout.channels) {
      const nlcs::ChannelOptics& optics = channel.optics;
      // %.17g: the test compares these with `nlcs design --json`, digit for digit.
      std::printf("channel %s z_eff_m %.17g S %.17g regime %s\n", channel.name.c_str(),
                  optics.z_eff.value_or(0.0), optics.scale.value_or(0.0), nlcs::RegimeName(optics.regime));
    }
    if (argc == 3) {
      const nlcs::OutputTarget target{argv[2], false, {path}, "dataset"};
      nlcs::CheckOutput(target);
      const nlcs::Provenance provenance{NLCS_PACKAGE_VERSION, "unknown", "nlcs_consumer", nlcs::UtcNow(), {}};
      const nlcs::SimulationReport report = nlcs::SimulateToFile(scene, target, 1, true, provenance);
      std::printf("simulated %d frame of %d channels into %s\n", report.frames, report.channels, argv[2]);
    }
  } catch (const std::exception& error) {  // nlcs::Error and the standard library's
    std::fprintf(stderr, "nlcs_consumer: %s\n", error.what());
    return 1;
  }
  return 0;
}
