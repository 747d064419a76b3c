#include "optics/fft.h"

#include <fftw3.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <tuple>
#include <vector>

#include "core/error.h"
#include "core/files.h"
#include "core/log.h"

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
  static char* ExportWisdom() { return fftw_export_wisdom_to_string(); }
  static bool ImportWisdom(const char* wisdom) { return fftw_import_wisdom_from_string(wisdom) != 0; }
  static void ForgetWisdom() { fftw_forget_wisdom(); }
  static constexpr const char* kWisdomSuffix = ".fftw";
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
  static char* ExportWisdom() { return fftwf_export_wisdom_to_string(); }
  static bool ImportWisdom(const char* wisdom) { return fftwf_import_wisdom_from_string(wisdom) != 0; }
  static void ForgetWisdom() { fftwf_forget_wisdom(); }
  static constexpr const char* kWisdomSuffix = ".fftwf";
};

// FFTW's planner is not thread-safe; every planner call holds this lock.
std::mutex& PlannerMutex() {
  static std::mutex mutex;
  return mutex;
}

struct Settings {
  int num_threads = 1;
  bool threads_initialised = false;
  std::string wisdom_store;  // folder; empty: timed plans are timed in each process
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

// FFTW's wisdom as a string (FFTW allocates it with malloc).
template <typename T>
std::string WisdomText() {
  char* text = Fftw<T>::ExportWisdom();
  NLCS_CHECK(text != nullptr, "FFTW could not export its wisdom");
  std::string copy(text);
  std::free(text);
  return copy;
}

// FFTW uses any wisdom of equal or greater rigour for a problem, ESTIMATE
// plans included, so a plan estimated after a timed one of the same
// (sub)problem would inherit the timed choice. An estimated plan is made with
// the wisdom set aside and then restored, so that it depends on nothing but
// the shape.
template <typename T, typename MakePlan>
auto PlanWithoutWisdom(const MakePlan& make) {
  const std::string saved = WisdomText<T>();
  Fftw<T>::ForgetWisdom();
  auto handle = make();
  NLCS_CHECK(Fftw<T>::ImportWisdom(saved.c_str()), "FFTW refused its own wisdom");
  return handle;
}

// A timed plan through the wisdom store: only the store's wisdom for this
// rigour and precision counts (none accumulated in this process, none of
// another rigour, which FFTW would prefer to an equal one), so the plan is
// what the store says or, for a shape it does not know yet, timed now and
// added to it. The store's lock is held throughout, so that two processes
// planning a new shape agree on one plan.
template <typename T, typename MakePlan>
auto PlanThroughStore(const std::string& store, FftRigor rigor, const MakePlan& make) {
  std::error_code error;
  std::filesystem::create_directories(store, error);
  if (error || !std::filesystem::is_directory(store)) {
    throw IoError(Concat(store, ": cannot make the FFT wisdom store (", error ? error.message() : "not a folder",
                         "); set NLCS_FFTW_WISDOM to a writable folder, or to nothing for none"));
  }
  const FileLock lock(store + "/lock", "FFT wisdom store lock", FileLock::Wait{});
  const std::string file = Concat(store, "/", FftRigorName(rigor), Fftw<T>::kWisdomSuffix);
  std::string known;
  if (std::filesystem::exists(file)) known = ReadRegularFile(file, "FFT wisdom", std::uintmax_t{64} << 20);
  Fftw<T>::ForgetWisdom();
  if (!known.empty() && !Fftw<T>::ImportWisdom(known.c_str())) {
    throw IoError(Concat(file, ": not FFTW wisdom this FFTW reads; delete it (its plans are then "
                               "timed again, and results may change in their last bits)"));
  }
  auto handle = make();
  if (const std::string updated = WisdomText<T>(); updated != known) {
    WriteFileAtomically(OutputTarget(file, /*overwrite=*/true, {}, "FFT wisdom"), updated);
  }
  return handle;
}

// A new plan, made by make(buffer, flags) on an FFTW-allocated scratch buffer
// of `elements` Elem values (MEASURE overwrites it) with `threads` threads.
// The caller holds PlannerMutex and caches the plan.
template <typename T, typename Elem, typename Make>
std::shared_ptr<const internal::FftPlan<T>> PlanOnScratchLocked(int threads, FftRigor rigor,
                                                                size_t elements, const Make& make,
                                                                const std::string& what) {
  InitThreadsLocked();
  Fftw<T>::PlanWithThreads(threads);
  const size_t bytes = sizeof(Elem) * elements;
  auto* buffer = static_cast<Elem*>(Fftw<T>::Malloc(bytes));
  if (buffer == nullptr) throw Error(Concat("FFT: cannot allocate ", bytes, " bytes for a plan"));
  const unsigned flags = RigorFlag(rigor);
  const auto plan_now = [&] { return make(buffer, flags); };
  const std::string& store = GlobalSettings().wisdom_store;
  typename Fftw<T>::PlanHandle handle = nullptr;
  try {
    if (rigor == FftRigor::kEstimate) {
      handle = PlanWithoutWisdom<T>(plan_now);
    } else if (!store.empty()) {
      try {
        handle = PlanThroughStore<T>(store, rigor, plan_now);
      } catch (const IoError& e) {
        // A store that cannot be used (a read-only home, a damaged file)
        // costs run-to-run reproducibility, never the run itself.
        Warn(Concat(e.what(), "; planning without the store from now on, so results may differ in "
                              "their last bits between runs"));
        GlobalSettings().wisdom_store.clear();
        handle = plan_now();
      }
    } else {
      handle = plan_now();
    }
  } catch (...) {
    Fftw<T>::Free(buffer);
    throw;
  }
  const int alignment = Fftw<T>::AlignmentOf(buffer);
  Fftw<T>::Free(buffer);
  NLCS_CHECK(handle != nullptr, "FFTW could not plan ", what);
  // Made only now: an FftPlan's destructor takes the planner lock, which the caller holds.
  auto plan = std::make_shared<internal::FftPlan<T>>();
  plan->handle = handle;
  plan->alignment = alignment;
  return plan;
}

template <typename T>
std::shared_ptr<const internal::FftPlan<T>> GetPlan(int ny, int nx, int sign, FftRigor rigor) {
  using Plan = internal::FftPlan<T>;
  using Complex = typename Fftw<T>::Complex;
  static std::map<PlanKey, std::shared_ptr<const Plan>> cache;
  std::lock_guard<std::mutex> lock(PlannerMutex());
  Settings& s = GlobalSettings();
  const PlanKey key{ny, nx, sign, s.num_threads, static_cast<int>(rigor)};
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  auto plan = PlanOnScratchLocked<T, Complex>(
      s.num_threads, rigor, size_t(nx) * ny,
      [&](Complex* buffer, unsigned flags) { return Fftw<T>::Plan2d(ny, nx, buffer, sign, flags); },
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
      s.num_threads, rigor, size_t(n - 1) * stride + size_t(howmany - 1) * dist + 1,
      [&](Complex* buffer, unsigned flags) {
        return Fftw<T>::PlanMany(n, howmany, stride, dist, buffer, sign, flags);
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
std::shared_ptr<const internal::FftPlan<double>> GetR2rPlan(int ny, int nx, fftw_r2r_kind kind,
                                                            FftRigor rigor) {
  using Plan = internal::FftPlan<double>;
  static std::map<R2rPlanKey, std::shared_ptr<const Plan>> cache;
  std::lock_guard<std::mutex> lock(PlannerMutex());
  Settings& s = GlobalSettings();
  const R2rPlanKey key{ny, nx, static_cast<int>(kind), s.num_threads, static_cast<int>(rigor)};
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  auto plan = PlanOnScratchLocked<double, double>(
      s.num_threads, rigor, size_t(nx) * ny,
      [&](double* buffer, unsigned flags) {
        return fftw_plan_r2r_2d(ny, nx, buffer, buffer, kind, kind, flags);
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

const char* FftRigorName(FftRigor rigor) {
  switch (rigor) {
    case FftRigor::kEstimate: return "estimate";
    case FftRigor::kMeasure: return "measure";
    case FftRigor::kPatient: return "patient";
  }
  return "?";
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

void SetFftWisdomStore(const std::string& folder) {
  std::lock_guard<std::mutex> lock(PlannerMutex());
  GlobalSettings().wisdom_store = folder;
}

std::string GetFftWisdomStore() {
  std::lock_guard<std::mutex> lock(PlannerMutex());
  return GlobalSettings().wisdom_store;
}

std::string DefaultFftWisdomStore() {
  if (const char* chosen = std::getenv("NLCS_FFTW_WISDOM")) return chosen;
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0 || host[0] == '\0') std::strcpy(host, "localhost");
  const std::string name = Concat("nlcs/fftw-wisdom-", host);
  if (const char* cache = std::getenv("XDG_CACHE_HOME"); cache && cache[0] == '/') {
    return Concat(cache, "/", name);
  }
  if (const char* home = std::getenv("HOME"); home && home[0] == '/') return Concat(home, "/.cache/", name);
  return "";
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

Dct2::Dct2(int ny, int nx, FftRigor rigor) : nx_(nx), ny_(ny) {
  if (nx < 1 || ny < 1) {
    throw InvalidArgument(Concat("DCT shape ", ny, "x", nx, ": both sides must be >= 1"));
  }
  forward_scale_x_ = DctForwardScale(nx);
  forward_scale_y_ = DctForwardScale(ny);
  inverse_scale_x_ = DctInverseScale(nx);
  inverse_scale_y_ = DctInverseScale(ny);
  forward_ = GetR2rPlan(ny, nx, FFTW_REDFT10, rigor);
  backward_ = GetR2rPlan(ny, nx, FFTW_REDFT01, rigor);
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
