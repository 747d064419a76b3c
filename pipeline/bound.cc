#include "pipeline/bound.h"

#include "core/error.h"
#include "optics/resample.h"
#include "retrieval/metrics.h"
#include "sensor/sensor.h"
#include "sim/system.h"

namespace nlcs {

SceneBound SceneZernikeBound(const Scene& scene, int num_modes) {
  if (num_modes < 2) {
    // Before the simulation, which takes seconds; ZernikeCramerRao says the same.
    throw InvalidArgument(Concat("Cramer-Rao bound over Noll modes 2..", num_modes,
                                 ": give at least 2 (piston, mode 1, moves no count and is left out)"));
  }
  const SystemSimulator sim(scene, 1);
  const Sensor sensor(scene);
  SceneBound out;
  out.photons_per_frame = scene.source.photons_per_frame;
  const RealArray<double> truth = sim.PupilPhase(0);
  // Expected photo-electrons: no dark signal in them.
  const std::vector<Plane> planes =
      sensor.Stretch(sim.ChannelElectrons(truth), &out.warnings, DarkSignal::kRemoved);
  Image truth_image(sim.pupil_grid());
  truth_image.data = truth;
  const RealArray<double> on_grid = SampleScaled(truth_image, sensor.grid(), 1.0);
  out.truth_rms_rad =
      ComparePhase(RealArray<double>::Zero(on_grid.rows(), on_grid.cols()), on_grid, sensor.mask(), sensor.grid())
          .rms_rad;
  out.bound = ZernikeCramerRao(sensor.grid(), sensor.wavelength(), planes, sensor.pupil(), on_grid, sensor.mask(),
                               0.5 * scene.relay.beam_diameter, num_modes);
  return out;
}

}  // namespace nlcs
