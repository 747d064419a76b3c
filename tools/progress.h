// A progress bar on stderr ("frames 12/100  3.1/s  29 s left"), drawn only
// when stderr is a terminal so logs and CI stay quiet.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace nlcs::cli {

class ProgressBar {
 public:
  ProgressBar(std::string what, int total)
      : what_(std::move(what)), total_(total), active_(::isatty(STDERR_FILENO) == 1),
        start_(std::chrono::steady_clock::now()) {}
  ~ProgressBar() {
    if (active_ && drawn_) std::fprintf(stderr, "\n");
  }
  // `total`, when given, replaces the one the bar was made with.
  void Update(int done, int total = -1) {
    if (total >= 0) total_ = total;
    if (!active_) return;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double rate = seconds > 0 ? done / seconds : 0.0;
    const double left = rate > 0 ? (total_ - done) / rate : 0.0;
    constexpr int kWidth = 30;
    const int filled = total_ > 0 ? kWidth * done / total_ : kWidth;
    std::fprintf(stderr, "\r%s [%s%s] %d/%d  %.2f/s  %.0f s left ", what_.c_str(),
                 std::string(filled, '#').c_str(), std::string(kWidth - filled, '.').c_str(), done,
                 total_, rate, left);
    std::fflush(stderr);
    drawn_ = true;
  }

 private:
  std::string what_;
  int total_;
  bool active_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace nlcs::cli
