#include "optics/fft.h"

#include <fftw3.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>
#include <tuple>
#include <vector>

#include "core/error.h"

namespace nlcs {
namespace {

// FFTW's double and float APIs behind one name per operation.
template <typename T>
struct Fftw;

template <>
struct Fftw<double> {
  using Complex = fftw_complex;
  using PlanHandle = fftw_plan;
  static PlanHandle Plan2d(int ny, int nx, Complex* buf, int sign, unsigned flags) {
    return fftw_plan_dft_2d(ny, nx, buf, buf, sign, flags);
  }
  static PlanHandle PlanMany(int n, int howmany, int stride, int dist, Complex* buf, int sign,
                             unsigned flags) {
    return fftw_plan_many_dft(1, &n, howmany, buf, nullptr, stride, dist, buf, nullptr, stride, dist,
                              sign, flags);
  }
  static void Execute(PlanHandle p, Complex* data) { fftw_execute_dft(p, data, data); }
  static void Destroy(PlanHandle p) { fftw_destroy_plan(p); }
  static void* Malloc(size_t bytes) { return fftw_malloc(bytes); }
  static void Free(void* p) { fftw_free(p); }
  static int AlignmentOf(void* p) { return fftw_alignment_of(static_cast<double*>(p)); }
  static void PlanWithThreads(int n) { fftw_plan_with_nthreads(n); }
};

template <>
struct Fftw<float> {
  using Complex = fftwf_complex;
  using PlanHandle = fftwf_plan;
  static PlanHandle Plan2d(int ny, int nx, Complex* buf, int sign, unsigned flags) {
    return fftwf_plan_dft_2d(ny, nx, buf, buf, sign, flags);
  }
  static PlanHandle PlanMany(int n, int howmany, int stride, int dist, Complex* buf, int sign,
                             unsigned flags) {
    return fftwf_plan_many_dft(1, &n, howmany, buf, nullptr, stride, dist, buf, nullptr, stride,
                               dist, sign, flags);
  }
  static void Execute(PlanHandle p, Complex* data) { fftwf_execute_dft(p, data, data); }
  static void Destroy(PlanHandle p) { fftwf_destroy_plan(p); }
  static void* Malloc(size_t bytes) { return fftwf_malloc(bytes); }
  static void Free(void* p) { fftwf_free(p); }
  static int AlignmentOf(void* p) { return fftwf_alignment_of(static_cast<float*>(p)); }
  static void PlanWithThreads(int n) { fftwf_plan_with_nthreads(n); }
};

// FFTW's planner is not thread-safe; every planner call holds this lock.
std::mutex& PlannerMutex() {
  static std::mutex mutex;
  return mutex;
}

struct Settings {
  FftRigor rigor = FftRigor::kMeasure;
  int num_threads = 1;
  bool threads_initialised = false;
};
Settings& GlobalSettings() {
  static Settings settings;
  return settings;
}

unsigned RigorFlag(FftRigor rigor) {
  switch (rigor) {
    case FftRigor::kEstimate: return FFTW_ESTIMATE;
    case FftRigor::kMeasure: return FFTW_MEASURE;
    case FftRigor::kPatient: return FFTW_PATIENT;
  }
  return FFTW_ESTIMATE;
}

void InitThreadsLocked() {
  Settings& s = GlobalSettings();
  if (!s.threads_initialised) {
    NLCS_CHECK(fftw_init_threads() != 0, "fftw_init_threads failed");
    NLCS_CHECK(fftwf_init_threads() != 0, "fftwf_init_threads failed");
    s.threads_initialised = true;
  }
}

}  // namespace

namespace internal {
template <typename T>
struct FftPlan {
  typename Fftw<T>::PlanHandle handle = nullptr;
  int alignment = 0;  // fftw_alignment_of the buffer the plan was made on
  ~FftPlan() {
    std::lock_guard<std::mutex> lock(PlannerMutex());
    Fftw<T>::Destroy(handle);
  }
};
}  // namespace internal

namespace {

// key: ny, nx, sign, threads, rigor
using PlanKey = std::tuple<int, int, int, int, int>;

// A new plan, made by make(buffer) on an FFTW-allocated scratch buffer of
// `elements` Elem values (MEASURE overwrites it) with `threads` threads. The
// caller holds PlannerMutex and caches the plan.
template <typename T, typename Elem, typename Make>
std::shared_ptr<const internal::FftPlan<T>> PlanOnScratchLocked(int threads, size_t elements,
                                                                const Make& make,
                                                                const std::string& what) {
  InitThreadsLocked();
  Fftw<T>::PlanWithThreads(threads);
  const size_t bytes = sizeof(Elem) * elements;
  auto* buffer = static_cast<Elem*>(Fftw<T>::Malloc(bytes));
  if (buffer == nullptr) throw Error(Concat("FFT: cannot allocate ", bytes, " bytes for a plan"));
  auto plan = std::make_shared<internal::FftPlan<T>>();
  plan->handle = make(buffer);
  plan->alignment = Fftw<T>::AlignmentOf(buffer);
  Fftw<T>::Free(buffer);
  NLCS_CHECK(plan->handle != nullptr, "FFTW could not plan ", what);
  return plan;
}

template <typename T>
std::shared_ptr<const internal::FftPlan<T>> GetPlan(int ny, int nx, int sign,
                                                    std::optional<FftRigor> rigor) {
  using Plan = internal::FftPlan<T>;
  using Complex = typename Fftw<T>::Complex;
  static std::map<PlanKey, std::shared_ptr<const Plan>> cache;
  std::lock_guard<std::mutex> lock(PlannerMutex());
  Settings& s = GlobalSettings();
  const FftRigor use = rigor.value_or(s.rigor);
  const PlanKey key{ny, nx, sign, s.num_threads, static_cast<int>(use)};
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  auto plan = PlanOnScratchLocked<T, Complex>(
      s.num_threads, size_t(nx) * ny,
      [&](Complex* buffer) { return Fftw<T>::Plan2d(ny, nx, buffer, sign, RigorFlag(use)); },
      Concat("a ", ny, "x", nx, " transform"));
  cache.emplace(key, plan);
  return plan;
}

// key: n, howmany, stride, dist, sign, threads, rigor
using LinePlanKey = std::tuple<int, int, int, int, int, int, int>;

// A cached in-place plan of `howmany` 1-D transforms of n samples, sample
// stride `stride`, transform k starting at k * dist.
template <typename T>
std::shared_ptr<const internal::FftPlan<T>> GetLinePlan(int n, int howmany, int stride, int dist,
                                                        int sign, FftRigor rigor) {
  using Plan = internal::FftPlan<T>;
  using Complex = typename Fftw<T>::Complex;
  static std::map<LinePlanKey, std::shared_ptr<const Plan>> cache;
  std::lock_guard<std::mutex> lock(PlannerMutex());
  Settings& s = GlobalSettings();
  const LinePlanKey key{n, howmany, stride, dist, sign, s.num_threads, static_cast<int>(rigor)};
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  auto plan = PlanOnScratchLocked<T, Complex>(
      s.num_threads, size_t(n - 1) * stride + size_t(howmany - 1) * dist + 1,
      [&](Complex* buffer) {
        return Fftw<T>::PlanMany(n, howmany, stride, dist, buffer, sign, RigorFlag(rigor));
      },
      Concat(howmany, " transforms of ", n));
  cache.emplace(key, plan);
  return plan;
}

template <typename T>
void ExecutePlan(typename Fftw<T>::PlanHandle handle, int plan_alignment, std::complex<T>* data,
                 size_t count) {
  auto* as_fftw = reinterpret_cast<typename Fftw<T>::Complex*>(data);
  if (Fftw<T>::AlignmentOf(data) == plan_alignment) {
    Fftw<T>::Execute(handle, as_fftw);
    return;
  }
  // A plan may use SIMD that needs its planning alignment: go through an aligned copy.
  const size_t bytes = sizeof(std::complex<T>) * count;
  auto* scratch = static_cast<typename Fftw<T>::Complex*>(Fftw<T>::Malloc(bytes));
  if (scratch == nullptr) throw Error(Concat("FFT: cannot allocate ", bytes, " bytes"));
  std::memcpy(static_cast<void*>(scratch), data, bytes);
  Fftw<T>::Execute(handle, scratch);
  std::memcpy(static_cast<void*>(data), scratch, bytes);
  Fftw<T>::Free(scratch);
}

// key: ny, nx, FFTW r2r kind, threads, rigor
using R2rPlanKey = std::tuple<int, int, int, int, int>;

// A cached in-place 2-D real-to-real plan of one kind along both axes.
std::shared_ptr<const internal::FftPlan<double>> GetR2rPlan(int ny, int nx, fftw_r2r_kind kind) {
  using Plan = internal::FftPlan<double>;
  static std::map<R2rPlanKey, std::shared_ptr<const Plan>> cache;
  std::lock_guard<std::mutex> lock(PlannerMutex());
  Settings& s = GlobalSettings();
  const R2rPlanKey key{ny, nx, static_cast<int>(kind), s.num_threads, static_cast<int>(s.rigor)};
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  auto plan = PlanOnScratchLocked<double, double>(
      s.num_threads, size_t(nx) * ny,
      [&](double* buffer) {
        return fftw_plan_r2r_2d(ny, nx, buffer, buffer, kind, kind, RigorFlag(s.rigor));
      },
      Concat("a ", ny, "x", nx, " r2r transform"));
  cache.emplace(key, plan);
  return plan;
}

void ExecuteR2rPlan(fftw_plan handle, int plan_alignment, double* data, size_t count) {
  if (fftw_alignment_of(data) == plan_alignment) {
    fftw_execute_r2r(handle, data, data);
    return;
  }
  // As for complex plans: SIMD codelets need the planning alignment.
  const size_t bytes = sizeof(double) * count;
  auto* scratch = static_cast<double*>(fftw_malloc(bytes));
  if (scratch == nullptr) throw Error(Concat("DCT: cannot allocate ", bytes, " bytes"));
  std::memcpy(scratch, data, bytes);
  fftw_execute_r2r(handle, scratch, scratch);
  std::memcpy(data, scratch, bytes);
  fftw_free(scratch);
}

// Along an axis of n samples, FFTW's REDFT10 gives 2 sum_n x[n] cos(...), so
// the orthonormal DCT-II is REDFT10 times s(k)/2; REDFT01 computes
// X[0] + 2 sum_{k>=1} X[k] cos(...), so the DCT-III is REDFT01 of X[k] times
// s(0) for k = 0 and s(k)/2 otherwise (see fft.h for s).
std::vector<double> DctForwardScale(int n) {
  std::vector<double> scale(n, 1.0 / std::sqrt(2.0 * n));
  scale[0] = 0.5 / std::sqrt(static_cast<double>(n));
  return scale;
}
std::vector<double> DctInverseScale(int n) {
  std::vector<double> scale(n, 1.0 / std::sqrt(2.0 * n));
  scale[0] = 1.0 / std::sqrt(static_cast<double>(n));
  return scale;
}

}  // namespace

void SetFftRigor(FftRigor rigor) {
  std::lock_guard<std::mutex> lock(PlannerMutex());
  GlobalSettings().rigor = rigor;
}
FftRigor GetFftRigor() {
  std::lock_guard<std::mutex> lock(PlannerMutex());
  return GlobalSettings().rigor;
}
void SetFftThreads(int num_threads) {
  if (num_threads < 1 || num_threads > 1024) {
    throw InvalidArgument(Concat("FFT threads = ", num_threads, ": must be 1..1024"));
  }
  std::lock_guard<std::mutex> lock(PlannerMutex());
  GlobalSettings().num_threads = num_threads;
}
int GetFftThreads() {
  std::lock_guard<std::mutex> lock(PlannerMutex());
  return GlobalSettings().num_threads;
}

bool ImportFftWisdom(const std::string& path_prefix) {
  std::lock_guard<std::mutex> lock(PlannerMutex());
  const bool d = fftw_import_wisdom_from_filename((path_prefix + ".fftw").c_str()) != 0;
  const bool f = fftwf_import_wisdom_from_filename((path_prefix + ".fftwf").c_str()) != 0;
  return d && f;
}

void ExportFftWisdom(const std::string& path_prefix) {
  std::lock_guard<std::mutex> lock(PlannerMutex());
  if (fftw_export_wisdom_to_filename((path_prefix + ".fftw").c_str()) == 0 ||
      fftwf_export_wisdom_to_filename((path_prefix + ".fftwf").c_str()) == 0) {
    throw IoError(Concat(path_prefix, ".fftw[f]: cannot write FFTW wisdom; check the folder "
                         "exists and is writable"));
  }
}

template <typename T>
Fft2<T>::Fft2(int ny, int nx) : nx_(nx), ny_(ny) {
  if (nx < 1 || ny < 1) {
    throw InvalidArgument(Concat("FFT shape ", ny, "x", nx, ": both sides must be >= 1"));
  }
  forward_ = GetPlan<T>(ny, nx, FFTW_FORWARD, std::nullopt);
  backward_ = GetPlan<T>(ny, nx, FFTW_BACKWARD, std::nullopt);
}

template <typename T>
Fft2<T>::Fft2(int ny, int nx, FftRigor rigor) : nx_(nx), ny_(ny) {
  if (nx < 1 || ny < 1) {
    throw InvalidArgument(Concat("FFT shape ", ny, "x", nx, ": both sides must be >= 1"));
  }
  forward_ = GetPlan<T>(ny, nx, FFTW_FORWARD, rigor);
  backward_ = GetPlan<T>(ny, nx, FFTW_BACKWARD, rigor);
}

template <typename T>
void Fft2<T>::Forward(std::complex<T>* data) const {
  ExecutePlan<T>(forward_->handle, forward_->alignment, data, size_t(nx_) * ny_);
}

template <typename T>
void Fft2<T>::InverseUnscaled(std::complex<T>* data) const {
  ExecutePlan<T>(backward_->handle, backward_->alignment, data, size_t(nx_) * ny_);
}

template <typename T>
void Fft2<T>::Inverse(std::complex<T>* data) const {
  InverseUnscaled(data);
  const size_t n = size_t(nx_) * ny_;
  const T scale = T(1) / static_cast<T>(n);
  for (size_t k = 0; k < n; ++k) data[k] *= scale;
}

// Rotates each axis by N/2: to FFT order moves element N/2 to 0, the reverse
// moves 0 to N/2. (For odd N the two differ by one sample, hence the flag.)
template <typename T>
void Fft2<T>::Shift(std::complex<T>* data, bool to_fft_order) const {
  const int sx = to_fft_order ? nx_ / 2 : nx_ - nx_ / 2;
  const int sy = to_fft_order ? ny_ / 2 : ny_ - ny_ / 2;
  if (sy != 0 && sy != ny_) {
    std::vector<std::complex<T>> rows(data, data + size_t(nx_) * ny_);
    for (int i = 0; i < ny_; ++i) {
      std::memcpy(static_cast<void*>(data + size_t(i) * nx_), rows.data() + size_t((i + sy) % ny_) * nx_,
                  sizeof(std::complex<T>) * nx_);
    }
  }
  if (sx != 0 && sx != nx_) {
    for (int i = 0; i < ny_; ++i) {
      std::complex<T>* row = data + size_t(i) * nx_;
      std::rotate(row, row + sx, row + nx_);
    }
  }
}

template <typename T>
void Fft2<T>::CentredForward(std::complex<T>* data) const {
  Shift(data, true);
  Forward(data);
  Shift(data, false);
}

template <typename T>
void Fft2<T>::CentredInverse(std::complex<T>* data) const {
  Shift(data, true);
  Inverse(data);
  Shift(data, false);
}

template <typename T>
void Fft2<T>::CentredInverseUnscaled(std::complex<T>* data) const {
  Shift(data, true);
  InverseUnscaled(data);
  Shift(data, false);
}

template class Fft2<float>;
template class Fft2<double>;

template <typename T>
Fft2Band<T>::Fft2Band(int ny, int nx, int row_begin, int row_end, FftRigor rigor)
    : nx_(nx), ny_(ny), row_begin_(row_begin), row_end_(row_end) {
  if (nx < 1 || ny < 1) {
    throw InvalidArgument(Concat("FFT shape ", ny, "x", nx, ": both sides must be >= 1"));
  }
  if (row_begin < 0 || row_end > ny || row_begin >= row_end) {
    throw InvalidArgument(Concat("FFT row band [", row_begin, ", ", row_end, "): must lie in [0, ",
                                 ny, ") and hold at least one row"));
  }
  const int rows = row_end - row_begin;
  rows_forward_ = GetLinePlan<T>(nx, rows, 1, nx, FFTW_FORWARD, rigor);
  rows_backward_ = GetLinePlan<T>(nx, rows, 1, nx, FFTW_BACKWARD, rigor);
  columns_forward_ = GetLinePlan<T>(ny, nx, nx, 1, FFTW_FORWARD, rigor);
  columns_backward_ = GetLinePlan<T>(ny, nx, nx, 1, FFTW_BACKWARD, rigor);
}

template <typename T>
void Fft2Band<T>::Forward(std::complex<T>* data) const {
  const size_t band = size_t(row_end_ - row_begin_) * nx_;
  ExecutePlan<T>(rows_forward_->handle, rows_forward_->alignment, data + size_t(row_begin_) * nx_, band);
  ExecutePlan<T>(columns_forward_->handle, columns_forward_->alignment, data, size_t(nx_) * ny_);
}

template <typename T>
void Fft2Band<T>::InverseUnscaled(std::complex<T>* data) const {
  const size_t band = size_t(row_end_ - row_begin_) * nx_;
  ExecutePlan<T>(columns_backward_->handle, columns_backward_->alignment, data, size_t(nx_) * ny_);
  ExecutePlan<T>(rows_backward_->handle, rows_backward_->alignment, data + size_t(row_begin_) * nx_, band);
  std::fill(data, data + size_t(row_begin_) * nx_, std::complex<T>(0));
  std::fill(data + size_t(row_end_) * nx_, data + size_t(ny_) * nx_, std::complex<T>(0));
}

template class Fft2Band<float>;
template class Fft2Band<double>;

Dct2::Dct2(int ny, int nx) : nx_(nx), ny_(ny) {
  if (nx < 1 || ny < 1) {
    throw InvalidArgument(Concat("DCT shape ", ny, "x", nx, ": both sides must be >= 1"));
  }
  forward_scale_x_ = DctForwardScale(nx);
  forward_scale_y_ = DctForwardScale(ny);
  inverse_scale_x_ = DctInverseScale(nx);
  inverse_scale_y_ = DctInverseScale(ny);
  forward_ = GetR2rPlan(ny, nx, FFTW_REDFT10);
  backward_ = GetR2rPlan(ny, nx, FFTW_REDFT01);
}

void Dct2::Forward(double* data) const {
  ExecuteR2rPlan(forward_->handle, forward_->alignment, data, size_t(nx_) * ny_);
  for (int i = 0; i < ny_; ++i) {
    double* row = data + size_t(i) * nx_;
    for (int j = 0; j < nx_; ++j) row[j] *= forward_scale_y_[i] * forward_scale_x_[j];
  }
}

void Dct2::Inverse(double* data) const {
  for (int i = 0; i < ny_; ++i) {
    double* row = data + size_t(i) * nx_;
    for (int j = 0; j < nx_; ++j) row[j] *= inverse_scale_y_[i] * inverse_scale_x_[j];
  }
  ExecuteR2rPlan(backward_->handle, backward_->alignment, data, size_t(nx_) * ny_);
}

}  // namespace nlcs
