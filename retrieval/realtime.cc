#include "retrieval/realtime.h"

#include <cmath>
#include <complex>
#include <optional>
#include <stdexcept>

#include "core/error.h"
#include "optics/aperture.h"
#include "optics/fft.h"
#include "optics/unwrap.h"
#include "retrieval/internal/gs_kernels.h"
#include "retrieval/stretch.h"

namespace nlcs {
namespace {

// One axis of the stretch (stretch.h's OverlapBands) in single precision:
// output cell k sums weight[offset[k] + i] x input[first[k] + i], i < count[k].
struct AxisWeights {
  std::vector<int> first, count, offset;
  std::vector<float> weight;
};

AxisWeights SinglePrecision(const OverlapBands& bands) {
  return {bands.first, bands.count, bands.offset, std::vector<float>(bands.weight.begin(), bands.weight.end())};
}

// A rotated stretch (stretch.h's OverlapMatrix) in single precision: cell k
// sums weight[e] x input[index[e]], e in [start[k], start[k + 1]).
struct CellWeights {
  std::vector<int> start, index;
  std::vector<float> weight;
};

}  // namespace

void RealtimeOptions::Validate() const {
  if (iterations < 1) throw InvalidArgument(Concat("realtime.iterations = ", iterations, ": must be >= 1"));
  if (cold_iterations < 1) {
    throw InvalidArgument(Concat("realtime.cold_iterations = ", cold_iterations, ": must be >= 1"));
  }
}

struct RealtimeRetrieval::Prepared {
  Fft2<float> fft;
  struct Channel {
    int n_in = 0;
    bool separable = true;
    AxisWeights wx, wy;   // output columns from input columns; output rows from input rows
    CellWeights cells;    // a rotated channel's weights instead
    RealArray<float> coverage;  // the plane's weight: the fraction of each cell the ROI covers
    RealArray<float> flux_scale;  // 1 / that fraction (0 off the ROI): flux over the area covered
  };
  std::vector<Channel> channels;     // in order of z_eff (the GS order)
  std::vector<int> order;            // channels[s] is the caller's channel order[s]
  std::vector<std::vector<std::complex<float>>> hop_y, hop_x;  // pupil -> plane 0 -> ... -> pupil
  RealArray<float> pupil;            // known amplitude, unit power
  // The pupil's rows: the transforms into and out of the pupil plane skip the dark ones.
  std::optional<Fft2Band<float>> pupil_band;
  std::vector<int> samples;          // pupil samples (row-major indices)
  RealArray<double> mask;            // the same as a 0/1 array (cold unwrapping)
  int max_roi = 0;
  Prepared(const Grid& g, FftRigor rigor) : fft(g.ny, g.nx, rigor) {}
};

RealtimeRetrieval::RealtimeRetrieval(const Grid& grid, double wavelength, const std::vector<RealtimeChannel>& channels,
                                     const RealArray<double>& pupil_amplitude, RealtimeOptions options)
    : grid_(grid), options_(options) {
  grid.Validate("real-time retrieval grid");
  RequirePositive(wavelength, "wavelength (m)");
  options_.Validate();
  if (channels.empty()) throw InvalidArgument("real-time retrieval needs at least one channel");
  if (pupil_amplitude.rows() != grid.ny || pupil_amplitude.cols() != grid.nx) {
    throw InvalidArgument("real-time retrieval pupil amplitude: shape differs from the grid");
  }
  prepared_ = std::make_unique<Prepared>(grid, options_.fft_rigor);
  Prepared& p = *prepared_;
  for (size_t c = 0; c < channels.size(); ++c) p.order.push_back(static_cast<int>(c));
  std::sort(p.order.begin(), p.order.end(),
            [&](int a, int b) { return channels[a].z_eff < channels[b].z_eff; });
  for (int c : p.order) {
    const RealtimeChannel& ch = channels[c];
    const std::string who = "real-time channel " + ch.name;
    if (ch.roi_size < 1) throw InvalidArgument(Concat(who, ": ROI size ", ch.roi_size, " must be >= 1"));
    RequirePositive(ch.pixel_pitch, who + " pixel pitch (m)");
    if (!std::isfinite(ch.z_eff) || ch.z_eff == 0.0 || !std::isfinite(ch.scale) || ch.scale == 0.0) {
      throw InvalidArgument(Concat(who, ": at focus or z_eff / S not finite; the real-time path "
                                   "propagates Fresnel planes only"));
    }
    RequireFinite(ch.axis_x, who + " axis shift x (pixels)");
    RequireFinite(ch.axis_y, who + " axis shift y (pixels)");
    RequireFinite(ch.rotation, who + " rotation (rad)");
    Prepared::Channel out;
    out.n_in = ch.roi_size;
    // The full retrieval's stretch (stretch.h), its weights in single precision.
    const StretchPlan plan(ch.roi_size, ch.roi_size, {ch.pixel_pitch, ch.scale, ch.axis_x, ch.axis_y, ch.rotation},
                           grid);
    out.separable = plan.separable();
    if (out.separable) {
      out.wx = SinglePrecision(plan.bands_x());
      out.wy = SinglePrecision(plan.bands_y());
    } else {
      const OverlapMatrix& m = plan.matrix();
      out.cells = {m.start, m.index, std::vector<float>(m.weight.begin(), m.weight.end())};
    }
    // As StretchToCommonGrid does for an image without unusable pixels.
    const RealArray<double>& coverage = plan.coverage();
    out.coverage = WeightFromCoverage(coverage).cast<float>();
    out.flux_scale = CoveredAreaScale(coverage).cast<float>();
    p.max_roi = std::max(p.max_roi, ch.roi_size);
    p.channels.push_back(std::move(out));
  }
  // Sequential hops pupil -> plane 0 -> ... -> pupil, as their separable factors.
  auto hop = [&](double dz) {
    p.hop_y.emplace_back();
    p.hop_x.emplace_back();
    internal::SeparableFresnelHop(grid.ny, grid.nx, grid.dy, grid.dx, wavelength, dz, &p.hop_y.back(), &p.hop_x.back());
  };
  double previous = 0.0;
  for (int c : p.order) {
    hop(channels[c].z_eff - previous);
    previous = channels[c].z_eff;
  }
  hop(-previous);
  const double power = pupil_amplitude.square().sum();
  if (!(power > 0.0) || !pupil_amplitude.allFinite()) {
    throw InvalidArgument("real-time retrieval pupil amplitude: all zero or not finite");
  }
  p.pupil = (pupil_amplitude / std::sqrt(power)).cast<float>();
  p.pupil_band = internal::PupilRowBand<float>(pupil_amplitude, options_.fft_rigor);
  p.mask = PupilMask(pupil_amplitude);
  for (Eigen::Index k = 0; k < p.mask.size(); ++k) {
    if (p.mask.data()[k] > 0.0) p.samples.push_back(static_cast<int>(k));
  }
  if (p.samples.empty()) {
    throw InvalidArgument(Concat("real-time retrieval: no pupil sample has amplitude > ", kPupilMaskThreshold));
  }
}

RealtimeRetrieval::~RealtimeRetrieval() = default;

int RealtimeRetrieval::num_channels() const { return static_cast<int>(prepared_->channels.size()); }

int RealtimeRetrieval::roi_size(int channel) const {
  const Prepared& p = *prepared_;
  for (size_t s = 0; s < p.order.size(); ++s) {
    if (p.order[s] == channel) return p.channels[s].n_in;
  }
  throw InvalidArgument(Concat("real-time retrieval: no channel ", channel));
}

const std::vector<int>& RealtimeRetrieval::pupil_samples() const { return prepared_->samples; }

std::unique_ptr<RealtimeRetrieval::Workspace> RealtimeRetrieval::NewWorkspace() const {
  const Prepared& p = *prepared_;
  auto w = std::make_unique<Workspace>();
  w->field.resize(grid_.ny, grid_.nx);
  for (size_t s = 0; s < p.channels.size(); ++s) w->amplitude.emplace_back(grid_.ny, grid_.nx);
  w->pass.resize(p.max_roi, grid_.nx);
  w->unwrapped.resize(static_cast<Eigen::Index>(p.samples.size()));
  w->previous.resize(p.samples.size());
  Reset(*w);
  return w;
}

std::unique_ptr<RealtimeRetrieval::Workspace> RealtimeRetrieval::CopyWorkspace(const Workspace& w) const {
  return std::make_unique<Workspace>(w);
}

void RealtimeRetrieval::Reset(Workspace& w) const {
  const Prepared& p = *prepared_;
  w.field = p.pupil.cast<std::complex<float>>();  // flat
  w.cold = true;
  w.last_iterations = 0;
}

int RealtimeRetrieval::LastIterations(const Workspace& w) { return w.last_iterations; }

bool RealtimeRetrieval::Reconstruct(Workspace& w, const float* const* images, Eigen::VectorXf& phase) const {
  const Prepared& p = *prepared_;
  const int ny = grid_.ny, nx = grid_.nx;
  const Eigen::Index count = static_cast<Eigen::Index>(ny) * nx;

  // 1. The stretch: rows of the ROI onto the grid's columns, then columns
  // onto its rows (or, rotated, each cell from its pixels).
  for (size_t s = 0; s < p.channels.size(); ++s) {
    const Prepared::Channel& ch = p.channels[s];
    const float* image = images[p.order[s]];
    RealArray<float>& a = w.amplitude[s];
    double total = 0.0;
    if (!ch.separable) {
      const CellWeights& cw = ch.cells;
      float* out = a.data();
      const float* scale = ch.flux_scale.data();
      for (Eigen::Index k = 0; k < count; ++k) {
        float sum = 0.0f;
        for (int e = cw.start[k]; e < cw.start[k + 1]; ++e) sum += cw.weight[e] * std::max(image[cw.index[e]], 0.0f);
        // Over the area the ROI covers, as StretchToCommonGrid does.
        out[k] = sum * scale[k];
        total += out[k];
      }
    } else {
      const int n = ch.n_in;
      for (int i = 0; i < n; ++i) {
        const float* row = image + static_cast<std::ptrdiff_t>(i) * n;
        float* out = w.pass.data() + static_cast<std::ptrdiff_t>(i) * nx;
        for (int k = 0; k < nx; ++k) {
          const float* wt = ch.wx.weight.data() + ch.wx.offset[k];
          const float* in = row + ch.wx.first[k];
          float sum = 0.0f;
          for (int j = 0; j < ch.wx.count[k]; ++j) sum += wt[j] * std::max(in[j], 0.0f);
          out[k] = sum;
        }
      }
      for (int k = 0; k < ny; ++k) {
        float* out = a.data() + static_cast<std::ptrdiff_t>(k) * nx;
        std::fill(out, out + nx, 0.0f);
        const float* wt = ch.wy.weight.data() + ch.wy.offset[k];
        for (int j = 0; j < ch.wy.count[k]; ++j) {
          const float* in = w.pass.data() + static_cast<std::ptrdiff_t>(ch.wy.first[k] + j) * nx;
          const float c = wt[j];
          for (int x = 0; x < nx; ++x) out[x] += c * in[x];
        }
        // Over the area the ROI covers, as StretchToCommonGrid does.
        const float* scale = ch.flux_scale.data() + static_cast<std::ptrdiff_t>(k) * nx;
        for (int x = 0; x < nx; ++x) {
          out[x] *= scale[x];
          total += out[x];
        }
      }
    }
    if (!(total > 0.0) || !std::isfinite(total)) {
      Reset(w);
      return false;
    }
    const float inv = static_cast<float>(1.0 / total);
    float* v = a.data();
    for (Eigen::Index k = 0; k < count; ++k) v[k] = std::sqrt(v[k] * inv);
  }

  // 2. GS from the workspace's field.
  std::complex<float>* u = w.field.data();
  const int iterations = w.cold ? options_.cold_iterations : options_.iterations;
  // The field enters each iteration zero outside the pupil (the constraint,
  // or the flat start) and leaves the back hop zero outside the pupil's rows
  // (Fft2Band), so those two transforms and the constraint skip the dark rows.
  const Fft2Band<float>* band = p.pupil_band ? &*p.pupil_band : nullptr;
  const std::ptrdiff_t pupil_offset = band ? std::ptrdiff_t(band->row_begin()) * nx : 0;
  const std::ptrdiff_t pupil_count = band ? std::ptrdiff_t(band->row_end() - band->row_begin()) * nx : count;
  auto amplitude = [&](int s) { return w.amplitude[s].data(); };
  auto weight = [&](int s) { return p.channels[s].coverage.data(); };
  for (int it = 0; it < iterations; ++it) {
    internal::FresnelSweep(u, ny, nx, static_cast<int>(p.channels.size()), p.fft, band, band, p.hop_y, p.hop_x,
                           amplitude, weight);
    internal::ReplacePupilAmplitude(u + pupil_offset, p.pupil.data() + pupil_offset, pupil_count);
  }
  w.last_iterations = iterations;

  // 3. The phase at the pupil samples, unwrapped against the previous frame.
  const size_t m = p.samples.size();
  if (w.cold) {
    // Once per workspace (before the loop proper): Herraez on the grid, which allocates.
    RealArray<double> wrapped(ny, nx);
    for (Eigen::Index k = 0; k < count; ++k) wrapped.data()[k] = std::arg(u[k]);
    const RealArray<double> unwrapped = UnwrapReliability(wrapped, p.mask);
    for (size_t i = 0; i < m; ++i) w.unwrapped[static_cast<Eigen::Index>(i)] = static_cast<float>(unwrapped.data()[p.samples[i]]);
  } else {
    for (size_t i = 0; i < m; ++i) {
      const std::complex<float> z = u[p.samples[i]] * std::conj(w.previous[i]);
      w.unwrapped[static_cast<Eigen::Index>(i)] += std::atan2(z.imag(), z.real());
    }
  }
  for (size_t i = 0; i < m; ++i) w.previous[i] = u[p.samples[i]];
  if (!w.unwrapped.allFinite()) {
    Reset(w);
    return false;
  }
  w.cold = false;
  if (phase.size() != static_cast<Eigen::Index>(m)) phase.resize(static_cast<Eigen::Index>(m));
  phase = w.unwrapped.array() - w.unwrapped.mean();
  return true;
}

// ---------------------------------------------------------------- pipeline

struct RealtimePipeline::Worker {
  std::unique_ptr<RealtimeRetrieval::Workspace> workspace;
  std::vector<std::vector<float>> images;  // this worker's copy of its frame
  std::vector<const float*> pointers;
  Eigen::VectorXf phase;
  bool ok = false;
  bool busy = false;   // a frame is in or its result not yet collected
  bool ready = false;  // the result is there
  bool stop = false;
  std::mutex mutex;
  std::condition_variable wake;
  std::thread thread;
};

RealtimePipeline::RealtimePipeline(const RealtimeRetrieval& retrieval, int workers) : retrieval_(retrieval) {
  if (workers < 1 || workers > 64) throw InvalidArgument(Concat("realtime.threads = ", workers, ": must be in 1..64"));
  for (int i = 0; i < workers; ++i) {
    auto w = std::make_unique<Worker>();
    w->workspace = retrieval.NewWorkspace();
    for (int c = 0; c < retrieval.num_channels(); ++c) {
      const int n = retrieval.roi_size(c);
      w->images.emplace_back(static_cast<size_t>(n) * n);
      w->pointers.push_back(w->images.back().data());
    }
    w->phase.resize(static_cast<Eigen::Index>(retrieval.pupil_samples().size()));
    workers_.push_back(std::move(w));
  }
  for (auto& w : workers_) w->thread = std::thread([this, raw = w.get()] { Run(*raw); });
}

RealtimePipeline::~RealtimePipeline() {
  for (auto& w : workers_) {
    {
      std::lock_guard<std::mutex> lock(w->mutex);
      w->stop = true;
    }
    w->wake.notify_all();
  }
  for (auto& w : workers_) w->thread.join();
}

void RealtimePipeline::Run(Worker& w) {
  std::unique_lock<std::mutex> lock(w.mutex);
  for (;;) {
    w.wake.wait(lock, [&] { return w.stop || (w.busy && !w.ready); });
    if (w.stop) return;
    lock.unlock();
    const bool ok = retrieval_.Reconstruct(*w.workspace, w.pointers.data(), w.phase);
    lock.lock();
    w.ok = ok;
    w.ready = true;
    w.wake.notify_all();
  }
}

void RealtimePipeline::Submit(const float* const* images) {
  Worker& w = *workers_[static_cast<size_t>(submitted_ % workers())];
  std::unique_lock<std::mutex> lock(w.mutex);
  if (w.busy) throw std::logic_error("RealtimePipeline::Submit: collect frame k - workers first");
  for (size_t c = 0; c < w.images.size(); ++c) std::copy(images[c], images[c] + w.images[c].size(), w.images[c].begin());
  w.busy = true;
  w.ready = false;
  ++submitted_;
  lock.unlock();
  w.wake.notify_all();
}

bool RealtimePipeline::Collect(Eigen::VectorXf& phase) {
  if (collected_ >= submitted_) throw std::logic_error("RealtimePipeline::Collect: no frame outstanding");
  Worker& w = *workers_[static_cast<size_t>(collected_ % workers())];
  std::unique_lock<std::mutex> lock(w.mutex);
  w.wake.wait(lock, [&] { return w.ready; });
  if (phase.size() != w.phase.size()) phase.resize(w.phase.size());
  phase = w.phase;
  const bool ok = w.ok;
  w.busy = false;
  w.ready = false;
  ++collected_;
  return ok;
}

}  // namespace nlcs
