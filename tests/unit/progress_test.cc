// The CLI's progress display (tools/progress.h) on a clock the test turns:
// throttling, the final line of each stage, the estimate of the time left.
#include "tools/progress.h"

#include <doctest/doctest.h>

#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace nlcs::cli {
namespace {

struct Fixture {
  std::ostringstream out;
  double now = 100.0;  // s; any origin: the display only takes differences

  ProgressDisplayOptions Options(bool terminal) {
    ProgressDisplayOptions o;
    o.out = &out;
    o.terminal = terminal;
    o.clock = [this] { return now; };
    return o;
  }
  std::vector<std::string> Lines() const {
    std::vector<std::string> lines;
    std::istringstream in(out.str());
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    return lines;
  }
};

size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST_CASE("plain lines: at most one per interval and one at the end of the stage") {
  Fixture f;
  {
    ProgressDisplay display(f.Options(false));
    // 100 units at one per 0.5 s: 50 s, lines due at 5, 10, ..., 45 s, then the final one.
    for (long k = 0; k <= 100; ++k) {
      display.Report({"calibrate: planes", k, 100, "best chi2/dof 1.3"});
      f.now += 0.5;
    }
  }
  const std::vector<std::string> lines = f.Lines();
  REQUIRE(lines.size() == 10);
  CHECK(lines[0] == "calibrate: planes 10/100, best chi2/dof 1.3, 5.0 s elapsed, about 45 s left");
  CHECK(lines[1].find("calibrate: planes 20/100, best chi2/dof 1.3, 10 s elapsed, about 40 s left") == 0);
  CHECK(lines.back() == "calibrate: planes 100/100, best chi2/dof 1.3, done in 50 s");
  CHECK(f.out.str().find('\r') == std::string::npos);
}

TEST_CASE("plain lines: a short stage gives exactly its final line: a new stage ends the last one") {
  Fixture f;
  ProgressDisplay display(f.Options(false));
  display.Report({"imat: pokes", 1, 0, ""});
  f.now += 1.0;
  display.Report({"imat: pokes", 2, 0, ""});
  CHECK(f.out.str().empty());  // 1 s in: nothing yet
  f.now += 2.0;
  display.Report({"retrieve: gs", 1, 50, "cost 0.1"});  // ends the first stage, 3 s after it began
  CHECK(f.out.str() == "imat: pokes 2, done in 3.0 s\n");
  f.now += 0.5;
  display.Report({"retrieve: gs", 50, 50, "cost 0.01"});
  display.Report({"retrieve: gs", 50, 50, "cost 0.01"});  // a repeat of the last count: no second line
  display.Finish();
  CHECK(f.Lines() == std::vector<std::string>{"imat: pokes 2, done in 3.0 s", "retrieve: gs 50/50, cost 0.01, done in 0.5 s"});
}

TEST_CASE("the estimate: none before two samples with work between them and then from the stage's own rate") {
  Fixture f;
  ProgressDisplayOptions o = f.Options(false);
  o.line_interval = 0.0;  // a line per report
  ProgressDisplay display(o);
  display.Report({"acquire: pokes", 10, 100, ""});  // a resumed run: 10 done before this one began
  f.now += 10.0;
  display.Report({"acquire: pokes", 10, 100, ""});  // time passed, no work: still no rate
  f.now += 10.0;
  display.Report({"acquire: pokes", 30, 100, ""});  // 20 pokes in 20 s: 1 /s, 70 left
  f.now += 1.0;
  display.Report({"acquire: pokes", 99, 100, ""});  // a fast end: under a second left, never "0 s"
  const std::vector<std::string> lines = f.Lines();
  REQUIRE(lines.size() == 3);
  CHECK(lines[0] == "acquire: pokes 10/100, 10 s elapsed, time left not known yet");
  CHECK(lines[1] == "acquire: pokes 30/100, 20 s elapsed, about 1 min 10 s left");
  CHECK(lines[2] == "acquire: pokes 99/100, 21 s elapsed, less than 1 s left");
  CHECK(Count(f.out.str(), " 0 s left") == 0);
}

TEST_CASE("an unknown total: the count alone and no estimate") {
  Fixture f;
  ProgressDisplayOptions o = f.Options(false);
  o.line_interval = 1.0;
  ProgressDisplay display(o);
  for (long k = 1; k <= 4; ++k) {
    display.Report({"calibrate: jacobian columns", k, 0, ""});
    f.now += 1.0;
  }
  display.Finish();
  const std::vector<std::string> lines = f.Lines();
  REQUIRE(lines.size() == 4);
  CHECK(lines[0] == "calibrate: jacobian columns 2, 1.0 s elapsed, total not known");
  CHECK(lines[3] == "calibrate: jacobian columns 4, done in 4.0 s");
  CHECK(f.out.str().find("left") == std::string::npos);
}

TEST_CASE("the terminal bar: redrawn in place at most 10 times a second and a newline per stage") {
  Fixture f;
  {
    ProgressDisplayOptions o = f.Options(true);
    o.width = 200;  // room for the whole bar
    ProgressDisplay display(o);
    // 200 reports 1/64 s apart (exact in binary): drawn at the first and then
    // every 7th (7/64 s >= 0.1 s), 29 times in 3.1 s; then the stage's last
    // state, and the second stage's first and last drawings.
    for (long k = 1; k <= 200; ++k) {
      f.now = 100.0 + static_cast<double>(k - 1) / 64.0;
      display.Report({"simulate: frames", k, 400, ""});
    }
    f.now += 1.0 / 64.0;
    display.Report({"retrieve: lbfgs stage 1/4", 1, 300, "best cost 0.5"});
  }
  const std::vector<std::string> lines = f.Lines();
  REQUIRE(lines.size() == 2);
  CHECK(Count(lines[0], "\r") == 30);
  CHECK(Count(lines[1], "\r") == 2);
  CHECK(lines[0].find("\rsimulate: frames [############............] 200/400  done in 3.1 s") != std::string::npos);
  // The last redraw, at frame 197: 196 frames in 196/64 s, 203 to go.
  CHECK(lines[0].find("197/400  3.1 s elapsed, about 3.2 s left") != std::string::npos);
  CHECK(lines[1].find("\rretrieve: lbfgs stage 1/4 [") == 0);
  CHECK(lines[1].find("1/300, best cost 0.5  0.0 s elapsed, time left not known yet") != std::string::npos);
}

TEST_CASE("the terminal bar: narrowed and then dropped and then the detail to fit the terminal's width") {
  Fixture f;
  ProgressDisplayOptions o = f.Options(true);
  o.width = 80;
  ProgressDisplay display(o);
  display.Report({"simulate: frames", 1, 4, ""});
  // 17 + 43 columns of text and 3 of brackets leave 16 of the 79 for the bar.
  CHECK(f.out.str() == "\rsimulate: frames [####............] 1/4  0.0 s elapsed, time left not known yet");
  display.Finish();
  f.out.str("");
  display.Report({"retrieve: lbfgs stage 1/4", 2, 300, "best cost 0.5"});
  // 87 columns with the detail: it goes, and there is no room for a bar.
  CHECK(f.out.str() == "\rretrieve: lbfgs stage 1/4 2/300  0.0 s elapsed, time left not known yet");
  display.Finish();
  f.out.str("");
  display.Report({"calibrate: a stage whose name alone is longer than the terminal is wide, which is silly", 1, 3, ""});
  CHECK(f.out.str().size() == 1 + 79);  // cut
}

TEST_CASE("the terminal bar: a shorter redraw blanks the longer one: a message gets its own line") {
  Fixture f;
  ProgressDisplay display(f.Options(true));
  display.Report({"loop: frames", 1, 0, "residual 0.123 rad RMS"});
  const std::string first = "loop: frames 1, residual 0.123 rad RMS  0.0 s elapsed, total not known";
  CHECK(f.out.str() == "\r" + first);
  f.now += 1.0;
  display.Report({"loop: frames", 2, 0, "r"});
  const std::string second = "loop: frames 2, r  1.0 s elapsed, total not known";
  CHECK(f.out.str() == "\r" + first + "\r" + second + std::string(first.size() - second.size(), ' '));
  f.out.str("");
  display.Message("loop: measuring the interaction matrix");
  CHECK(f.out.str() == "\r" + std::string(second.size(), ' ') + "\rloop: measuring the interaction matrix\n");
}

TEST_CASE("an error ends the display without a final line: on a terminal the bar's line is closed") {
  for (const bool terminal : {false, true}) {
    Fixture f;
    try {
      ProgressDisplay display(f.Options(terminal));
      display.Report({"acquire: pokes", 0, 281, ""});
      f.now += 1.0;
      display.Report({"acquire: pokes", 1, 281, ""});
      throw std::runtime_error("poke 1 failed");
    } catch (const std::runtime_error&) {
    }
    const std::string text = f.out.str();
    CHECK(text.find("done in") == std::string::npos);
    if (terminal) {
      CHECK(text.back() == '\n');
    } else {
      CHECK(text.empty());  // 1 s in: no line was due
    }
  }
}

TEST_CASE("quiet: nothing at all and messages aside") {
  Fixture f;
  ProgressDisplayOptions o = f.Options(true);
  o.quiet = true;
  {
    ProgressDisplay display(o);
    for (long k = 0; k <= 10; ++k) {
      display.Report({"imat: pokes", k, 10, ""});
      f.now += 10.0;
    }
  }
  CHECK(f.out.str().empty());
}

TEST_CASE("durations read as a person would say them") {
  CHECK(FormatSeconds(0.44) == "0.4 s");
  CHECK(FormatSeconds(12.4) == "12 s");
  CHECK(FormatSeconds(185.0) == "3 min 05 s");
  CHECK(FormatSeconds(7620.0) == "2 h 07 min");
}

}  // namespace
}  // namespace nlcs::cli
