// The --json documents (io/json.h, io/result.h): written by nlohmann::json,
// valid JSON for NaN and infinite numbers (null, named in "warnings"), and
// parsed back by Python's strict reader.
#include "io/json.h"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

#include "core/error.h"
#include "io/result.h"
#include "test_util.h"

namespace nlcs {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Whether /usr/bin/python3's json.loads, refusing NaN / Infinity (which it
// otherwise accepts), reads `text` as one object. `check` is Python run on `doc`.
bool PythonAccepts(const std::string& text, const std::string& check = "True") {
  test::ScratchFolder dir("json");
  const std::string file = dir.Write("doc.json", text);
  const std::string script = dir.Write(
      "check.py",
      "import json, sys\n"
      "def refuse(c):\n"
      "    raise ValueError('non-standard constant ' + c)\n"
      "doc = json.loads(open(sys.argv[1]).read(), parse_constant=refuse)\n"
      "assert isinstance(doc, dict)\n"
      "assert " + check + ", doc\n");
  return std::system(("/usr/bin/python3 " + script + " " + file + " 2>/dev/null").c_str()) == 0;
}

TEST_CASE("DumpJson writes NaN and infinities as null and names each in warnings") {
  const nlohmann::json doc = {{"cost", kNaN},
                              {"ok", 1.5},
                              {"list", {1.0, kInf, -kInf}},
                              {"nested", {{"a/b", kNaN}}},
                              {"warnings", {"light leaves an ROI"}}};
  const std::string text = DumpJson(doc);
  CHECK(text.back() == '\n');
  CHECK(text.find('\n') == text.size() - 1);  // one line
  const nlohmann::json back = nlohmann::json::parse(text);
  CHECK(back["cost"].is_null());
  CHECK(back["ok"] == 1.5);
  CHECK(back["list"][0] == 1.0);
  CHECK(back["list"][1].is_null());
  CHECK(back["list"][2].is_null());
  CHECK(back["nested"]["a/b"].is_null());
  // The document's own warning first, then one per number lost, by JSON pointer.
  CHECK(back["warnings"] == nlohmann::json({"light leaves an ROI", "/cost: NaN written as null",
                                            "/list/1: Infinity written as null",
                                            "/list/2: -Infinity written as null",
                                            "/nested/a~1b: NaN written as null"}));
  CHECK(PythonAccepts(text, "doc['cost'] is None and len(doc['warnings']) == 5"));
}

TEST_CASE("DumpJson adds an empty warnings array to a finite document and refuses non-objects") {
  const std::string text = DumpJson({{"a", 1}, {"b", "x"}});
  CHECK(nlohmann::json::parse(text) == nlohmann::json({{"a", 1}, {"b", "x"}, {"warnings", nlohmann::json::array()}}));
  CHECK_THROWS_AS(DumpJson(nlohmann::json::array({1, 2})), InvalidArgument);
  CHECK_THROWS_AS(DumpJson({{"warnings", "not a list"}}), InvalidArgument);
}

TEST_CASE("the retrieval summary JSON stays valid with a NaN cost and awkward warning text") {
  ResultRecord r;
  r.algorithm = "lbfgs";
  r.termination = "cost became \"NaN\"";
  r.iterations = 12;
  r.final_cost = kNaN;
  r.seconds = 0.25;
  r.zernike_waves = {0.0, 0.01, -kInf};
  r.residual = RealArray<double>();
  r.residual_rms_waves = 0.012;
  r.residual_rms_waves_no_tilt = kNaN;
  // What the old hand-written escaping got wrong: control characters, tabs, newlines.
  r.warnings = {"z250: \\path\\ \"quoted\"\tand\nnewline \x01 control"};
  const std::string text = DumpJson(ResultSummaryJson(r));
  CHECK(PythonAccepts(text,
                      "doc['final_cost'] is None and doc['residual_rms_waves'] == 0.012 and "
                      "doc['residual_rms_waves_no_tilt'] is None and doc['zernike_noll'][2] is None and "
                      "doc['termination'] == 'cost became \"NaN\"' and doc['iterations'] == 12 and "
                      "doc['warnings'][0].endswith('newline \\x01 control') and "
                      "doc['warnings'][1:] == ['/final_cost: NaN written as null', "
                      "'/residual_rms_waves_no_tilt: NaN written as null', "
                      "'/zernike_noll/2: -Infinity written as null']"));
  // Without truth there is no residual key at all.
  r.residual.reset();
  const nlohmann::json back = nlohmann::json::parse(DumpJson(ResultSummaryJson(r)));
  CHECK_FALSE(back.contains("residual_rms_waves"));
  CHECK(back["zernike_units"] == "waves");
}

}  // namespace
}  // namespace nlcs
