// The CLI's display of the library's progress records (core/progress.h), on
// stderr:
//  * on a terminal, a live bar redrawn in place at most 10 times a second:
//      calibrate: planes [#########.............] 40/90, best chi2/dof 1.3  12 s elapsed, about 15 s left
//  * elsewhere (nohup, a batch system, a pipe) a plain line at most every
//    NLCS_PROGRESS_INTERVAL seconds (default 5) and once at the end of each
//    stage:
//      calibrate: planes 40/90, best chi2/dof 1.3, 12 s elapsed, about 15 s left
//  * nothing with --quiet (SetProgressQuiet); errors and warnings still print.
// A new stage starts a new line. The estimate of the time left comes from the
// stage's own rate, measured between its first report and its latest; before
// two reports with work done between them, or when the stage's total is not
// known, the line says so instead of guessing.
#pragma once

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <functional>
#include <iostream>
#include <mutex>
#include <ostream>
#include <string>

#include "core/log.h"
#include "core/progress.h"

namespace nlcs::cli {

// --quiet: every ProgressDisplay made afterwards shows nothing (set by
// ParseArguments, tools/arguments.h).
inline bool& ProgressQuietFlag() {
  static bool quiet = false;
  return quiet;
}
inline void SetProgressQuiet(bool quiet) { ProgressQuietFlag() = quiet; }

// "0.4 s", "12 s", "3 min 05 s", "2 h 07 min".
inline std::string FormatSeconds(double s) {
  char text[48];
  if (s < 10.0) {
    std::snprintf(text, sizeof text, "%.1f s", s);
  } else if (s < 60.0) {
    std::snprintf(text, sizeof text, "%.0f s", s);
  } else if (s < 3600.0) {
    const long t = std::lround(s);
    std::snprintf(text, sizeof text, "%ld min %02ld s", t / 60, t % 60);
  } else {
    const long t = std::lround(s / 60.0);
    std::snprintf(text, sizeof text, "%ld h %02ld min", t / 60, t % 60);
  }
  return text;
}

struct ProgressDisplayOptions {
  std::ostream* out = &std::cerr;
  bool terminal = false;  // draw the live bar (else plain lines)
  bool quiet = false;     // draw nothing
  // Seconds on a monotonic clock.
  std::function<double()> clock = [] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  };
  double redraw_interval = 0.1;  // s between two drawings of the bar
  double line_interval = 5.0;    // s between two plain lines
  int width = 80;                // terminal columns: the bar's line is cut to width - 1

  // The CLI's: stderr, a terminal if stderr is one (its width), --quiet, and
  // NLCS_PROGRESS_INTERVAL (seconds between plain lines) if set to a number > 0.
  static ProgressDisplayOptions ForStderr() {
    ProgressDisplayOptions o;
    o.terminal = ::isatty(STDERR_FILENO) == 1;
    o.quiet = ProgressQuietFlag();
    winsize size{};
    if (o.terminal && ::ioctl(STDERR_FILENO, TIOCGWINSZ, &size) == 0 && size.ws_col >= 20) o.width = size.ws_col;
    if (const char* text = std::getenv("NLCS_PROGRESS_INTERVAL")) {
      char* end = nullptr;
      const double seconds = std::strtod(text, &end);
      if (end != text && *end == '\0' && seconds > 0.0 && std::isfinite(seconds)) o.line_interval = seconds;
    }
    return o;
  }
};

class ProgressDisplay {
 public:
  ProgressDisplay() : ProgressDisplay(ProgressDisplayOptions::ForStderr()) {}
  explicit ProgressDisplay(ProgressDisplayOptions options) : o_(std::move(options)) {
    // A warning while the bar is drawn goes on its own line, the bar below it.
    if (o_.terminal && !o_.quiet) {
      previous_warning_handler_ = SetWarningHandler([this](const std::string& m) { Message("warning: " + m); });
      handler_set_ = true;
    }
  }
  // On the way out of an error the stage did not end: the bar's line is
  // closed (the error goes on its own line) and no final line is written.
  ~ProgressDisplay() {
    if (std::uncaught_exceptions() > exceptions_) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (o_.terminal && bar_length_ > 0) *o_.out << '\n' << std::flush;
    } else {
      Finish();
    }
    if (handler_set_) SetWarningHandler(previous_warning_handler_);
  }
  ProgressDisplay(const ProgressDisplay&) = delete;
  ProgressDisplay& operator=(const ProgressDisplay&) = delete;

  // The sink to hand to the library; valid while this display lives.
  ProgressSink Sink() {
    return [this](const Progress& p) { Report(p); };
  }

  void Report(const Progress& p) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (o_.quiet) return;
    const double now = o_.clock();
    if (!active_ || p.stage != current_.stage || p.done < current_.done) {
      EndStage(now);
      active_ = true;
      first_time_ = now;
      first_done_ = p.done;
      last_draw_ = now;
      last_line_ = now;
      drawn_final_ = false;
      bar_width_ = -1;
      samples_ = 0;
      current_ = p;
      latest_time_ = now;
      ++samples_;
      if (o_.terminal) Draw(now, false);
      return;
    }
    if (p.done != current_.done) ++samples_;
    current_ = p;
    latest_time_ = now;
    const bool complete = p.total > 0 && p.done >= p.total;
    if (o_.terminal) {
      if (complete || now - last_draw_ >= o_.redraw_interval) Draw(now, false);
    } else if (complete) {
      if (!drawn_final_) Line(now, true);
    } else if (now - last_line_ >= o_.line_interval) {
      Line(now, false);
    }
  }

  // One line of text (a status message, a warning) that should not be
  // written over by the bar. Printed even with --quiet.
  void Message(const std::string& line) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (o_.terminal && bar_length_ > 0) {
      *o_.out << '\r' << std::string(bar_length_, ' ') << '\r';
      bar_length_ = 0;
      last_draw_ = -1e300;  // the bar comes back at the next report
    }
    *o_.out << line << '\n' << std::flush;
  }

  // Ends the current stage: its final line (plain), or the bar's last state
  // and a newline (terminal). Call it before printing the results on stdout
  // (a terminal shows both streams); the destructor calls it too.
  void Finish() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (active_) EndStage(o_.clock());
  }

 private:
  // The text after the stage's name and count: "12 s elapsed, about 15 s left".
  std::string Timing(double now, bool final) const {
    const double elapsed = now - first_time_;
    if (final) return "done in " + FormatSeconds(elapsed);
    std::string text = FormatSeconds(elapsed) + " elapsed";
    if (current_.total <= 0) return text + ", total not known";
    if (current_.done >= current_.total) return text + ", finishing";
    const double span = latest_time_ - first_time_;
    const long work = current_.done - first_done_;
    if (samples_ < 2 || work <= 0 || span <= 0.0) return text + ", time left not known yet";
    const double left = static_cast<double>(current_.total - current_.done) * span / static_cast<double>(work);
    if (left < 1.0) return text + ", less than 1 s left";
    return text + ", about " + FormatSeconds(left) + " left";
  }

  std::string Count() const {
    std::string text = std::to_string(current_.done);
    if (current_.total > 0) text += "/" + std::to_string(current_.total);
    return text;
  }

  std::string Detail() const { return current_.detail.empty() ? "" : ", " + current_.detail; }

  void Line(double now, bool final) {
    *o_.out << current_.stage << ' ' << Count() << Detail() << ", " << Timing(now, final) << '\n' << std::flush;
    last_line_ = now;
    drawn_final_ = final;
  }

  // The bar's width is chosen once per stage, from the room a typical line
  // leaves (so that it does not jump between drawings), and is 0 when under 8
  // columns; the detail goes when the line would not fit, and a line that
  // still does not fit is cut.
  void Draw(double now, bool final) {
    const long limit = std::max(o_.width - 1, 10);
    if (bar_width_ < 0) {
      constexpr long kTiming = 40;  // "  1 min 05 s elapsed, about 3 min 36 s left"
      const long count = 2 * static_cast<long>(std::to_string(current_.total).size()) + 1;
      const long room = limit - static_cast<long>(current_.stage.size()) - 1 - count - kTiming - 3;
      bar_width_ = current_.total > 0 && room >= 8 ? std::min(room, 24L) : 0;
    }
    std::string text = current_.stage + ' ';
    if (bar_width_ > 0) {
      const long filled = std::clamp(bar_width_ * current_.done / current_.total, 0L, bar_width_);
      text += '[' + std::string(filled, '#') + std::string(bar_width_ - filled, '.') + "] ";
    }
    text += Count();
    const std::string timing = "  " + Timing(now, final);
    if (static_cast<long>(text.size() + Detail().size() + timing.size()) <= limit) text += Detail();
    text += timing;
    if (static_cast<long>(text.size()) > limit) text.resize(limit);
    const size_t length = text.size();
    if (text.size() < bar_length_) text += std::string(bar_length_ - text.size(), ' ');
    *o_.out << '\r' << text << std::flush;
    bar_length_ = length;
    last_draw_ = now;
  }

  // A stage ends when the next begins or the job does (`now`).
  void EndStage(double now) {
    if (!active_ || o_.quiet) return;
    if (o_.terminal) {
      Draw(now, true);
      *o_.out << '\n' << std::flush;
      bar_length_ = 0;
    } else if (!drawn_final_) {
      Line(now, true);
    }
    active_ = false;
  }

  ProgressDisplayOptions o_;
  const int exceptions_ = std::uncaught_exceptions();  // in flight when made
  std::mutex mutex_;
  WarningHandler previous_warning_handler_;
  bool handler_set_ = false;
  bool active_ = false;       // a stage has been reported and not ended
  Progress current_;          // its latest report
  double first_time_ = 0.0;   // when its first report came
  long first_done_ = 0;       // and what it said was done
  double latest_time_ = 0.0;  // when its latest report came
  int samples_ = 0;           // its reports with distinct counts
  double last_draw_ = 0.0;    // terminal: when the bar was last drawn
  size_t bar_length_ = 0;     // terminal: the visible bar's length
  long bar_width_ = -1;       // terminal: the stage's bar, in columns (-1: not chosen yet)
  double last_line_ = 0.0;    // plain: when the last line was written (or the stage began)
  bool drawn_final_ = false;  // plain: the stage's final line is written
};

}  // namespace nlcs::cli
