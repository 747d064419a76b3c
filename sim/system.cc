#include "sim/system.h"

#include <cmath>
#include <exception>

#include "core/error.h"
#include "optics/resample.h"
#include "scene/detector.h"
#include "scene/pupil.h"
#include "sim/pupil.h"

namespace nlcs {

SystemSimulator::SystemSimulator(const Scene& scene, int num_frames)
    : scene_(scene),
      layout_(DeriveLayout(scene)),
      pupil_grid_(PupilGrid(scene.relay.beam_diameter, scene.simulation.pupil_samples)),
      num_frames_(num_frames),
      detector_(scene.detector) {
  if (num_frames < 1 || num_frames > 1000000) {
    throw InvalidArgument(Concat("--frames = ", num_frames, ": must be 1..1000000"));
  }
  const double d = scene.relay.beam_diameter;
  const double wavelength = scene.source.wavelength;
  amplitude_ = TelescopePupil(scene.telescope, d, pupil_grid_);
  pupil_power_ = amplitude_.square().sum() * pupil_grid_.CellArea();

  if (scene.dm.enabled) {
    dm_.emplace(scene.dm, pupil_grid_, d);
    if (!scene.dm.shape.empty()) {
      dm_fit_ = dm_->FitWavefront(ZernikeWavefront(scene.dm.shape, pupil_grid_, d, wavelength));
      dm_->SetCommand(dm_fit_->command);
    }
    dm_phase_ = dm_->Phase(wavelength);
  } else {
    dm_phase_ = RealArray<double>::Zero(pupil_grid_.ny, pupil_grid_.nx);
  }

  if (scene.turbulence.enabled) {
    // The screen lives in the telescope pupil: samples scale by D_tel / d and
    // r0 moves to the source wavelength.
    PhaseScreenOptions window;
    window.n = pupil_grid_.nx;
    window.pitch = pupil_grid_.dx * scene.telescope.diameter / d;
    window.r0 = ScaleR0(scene.turbulence.r0, scene.turbulence.r0_wavelength, wavelength);
    window.outer_scale = scene.turbulence.outer_scale;
    turbulence_ = std::make_unique<FrozenFlow>(window, scene.turbulence.wind_speed,
                                               scene.turbulence.wind_direction,
                                               scene.turbulence.frame_rate, scene.turbulence.seed);
  }

  // One Collins operator per channel onto its ROI at pixel_oversample^2
  // sub-samples per pixel, centred on the ROI's centre pixel, or off it by the
  // scene's measured [calibration] shift; a pixel scale s magnifies the image
  // s times (the optics sees pixels of pitch / s).
  const CalibrationConfig& cal = scene.calibration;
  const int m = scene.simulation.pixel_oversample;
  for (size_t c = 0; c < layout_.channels.size(); ++c) {
    const ChannelLayout& ch = layout_.channels[c];
    const double pitch =
        scene.detector.pixel_pitch / CalibrationConfig::At(cal.pixel_scale, c, 1.0);
    const double centre = -0.5 * (m - 1) * pitch / m;
    const SampleOffset offset{centre - CalibrationConfig::At(cal.shift_x, c, 0.0) * pitch,
                              centre - CalibrationConfig::At(cal.shift_y, c, 0.0) * pitch};
    const Grid roi = Grid::Square(ch.roi.size * m, pitch / m);
    operators_.push_back(std::make_unique<MatrixCollins<float>>(
        pupil_grid_, roi, wavelength, ch.optics.matrix, ch.reduced_length, offset));
    electrons_per_channel_.push_back(scene.source.photons_per_frame * ch.flux_fraction *
                                     scene.detector.qe * CalibrationConfig::At(cal.flux, c, 1.0));
  }
}

Eigen::VectorXd SystemSimulator::BaseCommand() const {
  if (!dm_) return {};
  return dm_fit_ ? dm_fit_->command : Eigen::VectorXd::Zero(dm_->num_actuators());
}

RealArray<double> SystemSimulator::DmPhaseOf(const Eigen::VectorXd& command) const {
  if (!dm_) throw InvalidArgument("the scene has no [dm]: a DM command needs one");
  return dm_->PhaseOf(command, scene_.source.wavelength);
}

RealArray<double> SystemSimulator::PupilPhase(int k) const {
  if (k < 0 || k >= num_frames_) {
    throw InvalidArgument(Concat("frame ", k, ": must be in [0, ", num_frames_, ")"));
  }
  RealArray<double> phase = dm_phase_;
  if (turbulence_) phase += turbulence_->Frame(k);
  return phase;
}

std::vector<RealArray<double>> SystemSimulator::ChannelElectrons(
    const RealArray<double>& pupil_phase) const {
  NLCS_CHECK(pupil_phase.rows() == pupil_grid_.ny && pupil_phase.cols() == pupil_grid_.nx,
             "pupil phase shape");
  auto make_field = [&](const RealArray<double>& amplitude, const RealArray<double>& phase) {
    FieldF field(pupil_grid_, scene_.source.wavelength);
    for (Eigen::Index k = 0; k < field.data.size(); ++k) {
      field.data.data()[k] = std::complex<float>(std::polar(amplitude.data()[k], phase.data()[k]));
    }
    return field;
  };
  auto rotated = [&](const RealArray<double>& a, double angle) {
    Image image(pupil_grid_);
    image.data = a;
    return SampleRotated(image, angle);
  };
  const FieldF field = make_field(amplitude_, pupil_phase);
  const int m = scene_.simulation.pixel_oversample;
  // One channel per thread: each channel's arithmetic is the same on any number of threads.
  const int channels = static_cast<int>(operators_.size());
  std::vector<RealArray<double>> out(operators_.size());
  std::vector<std::exception_ptr> failed(operators_.size());  // no exception may leave the region
#pragma omp parallel for schedule(dynamic, 1)
  for (int c = 0; c < channels; ++c) {
    try {
      // A detector rotated by theta about the channel's axis sees the pupil
      // rotated by -theta (the lens and gaps are rotationally symmetric).
      const double rotation = CalibrationConfig::At(scene_.calibration.rotation, c, 0.0);
      const RealArray<double> fine =
          (rotation == 0.0
               ? operators_[c]->Forward(field)
               : operators_[c]->Forward(make_field(rotated(amplitude_, -rotation).max(0.0),
                                                   rotated(pupil_phase, -rotation))))
              .data.abs2()
              .cast<double>();
      const int size = layout_.channels[c].roi.size;
      RealArray<double> pixels(size, size);
      for (int i = 0; i < size; ++i) {
        for (int j = 0; j < size; ++j) {
          pixels(i, j) = fine.block(i * m, j * m, m, m).mean();
        }
      }
      // Intensity x pixel area / pupil power = the fraction of the channel's light in each pixel.
      const double pixel_area = std::pow(operators_[c]->output_grid().dx * m, 2);
      out[c] = pixels * (pixel_area / pupil_power_ * electrons_per_channel_[c]);
    } catch (...) {
      failed[c] = std::current_exception();
    }
  }
  for (const std::exception_ptr& e : failed) {
    if (e) std::rethrow_exception(e);
  }
  return out;
}

RealArray<double> SystemSimulator::DetectorElectrons(
    const std::vector<RealArray<double>>& channels) const {
  return WindowElectrons(channels, 0, 0, scene_.detector.nx, scene_.detector.ny);
}

RealArray<double> SystemSimulator::WindowElectrons(const std::vector<RealArray<double>>& channels,
                                                   int x, int y, int width, int height) const {
  NLCS_CHECK(width >= 1 && height >= 1 && x >= 0 && y >= 0 && x + width <= scene_.detector.nx &&
                 y + height <= scene_.detector.ny,
             "window on the detector");
  RealArray<double> frame = RealArray<double>::Zero(height, width);
  NLCS_CHECK(channels.size() == layout_.channels.size(), "one image per channel");
  for (size_t c = 0; c < channels.size(); ++c) {
    // The window lies on the detector: ROI pixels off it fall outside the window too.
    const Roi& roi = layout_.channels[c].roi;
    PasteRoi(channels[c], Roi{roi.x - x, roi.y - y, roi.size}, &frame);
  }
  return frame;
}

std::vector<RealArray<double>> SystemSimulator::ExposeChannels(
    const std::vector<RealArray<double>>& channels, std::mt19937_64& rng) const {
  const std::vector<std::uint16_t> adu = detector_.Expose(DetectorElectrons(channels), rng);
  const DetectorConfig& det = scene_.detector;
  RealArray<double> electrons(det.ny, det.nx);
  for (Eigen::Index k = 0; k < electrons.size(); ++k) {
    electrons.data()[k] = AduToElectrons(adu[static_cast<size_t>(k)], det.bias, det.gain);
  }
  std::vector<RealArray<double>> out;
  for (const ChannelLayout& ch : layout_.channels) out.push_back(CutRoi(electrons, ch.roi));
  return out;
}

SimulatedFrame SystemSimulator::Frame(int k, bool noiseless, std::mt19937_64& noise_rng) const {
  SimulatedFrame frame;
  frame.pupil_phase = PupilPhase(k);
  const RealArray<double> electrons = DetectorElectrons(ChannelElectrons(frame.pupil_phase));
  if (noiseless) {
    frame.adu_noiseless = detector_.ExposeNoiseless(electrons);
  } else {
    frame.adu = detector_.Expose(electrons, noise_rng);
  }
  return frame;
}

}  // namespace nlcs
