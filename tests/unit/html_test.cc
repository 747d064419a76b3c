// The run report page (io/html.h): base64 as RFC 4648 gives it, escaping of
// every text that comes from a scene, a file or a warning, and the Zernike
// chart's bars.
#include "io/html.h"

#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>

namespace nlcs {
namespace {

size_t Count(const std::string& text, const std::string& needle) {
  size_t n = 0;
  for (size_t at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++n;
  return n;
}

TEST_CASE("Base64 gives RFC 4648's test vectors") {
  // RFC 4648, section 10.
  CHECK(Base64("") == "");
  CHECK(Base64("f") == "Zg==");
  CHECK(Base64("fo") == "Zm8=");
  CHECK(Base64("foo") == "Zm9v");
  CHECK(Base64("foob") == "Zm9vYg==");
  CHECK(Base64("fooba") == "Zm9vYmE=");
  CHECK(Base64("foobar") == "Zm9vYmFy");
  CHECK(Base64(std::string("\xff\xfe\x00", 3)) == "//4A");
}

TEST_CASE("EscapeHtml leaves no markup and no control character") {
  CHECK(EscapeHtml("a<b>&\"c'") == "a&lt;b&gt;&amp;&quot;c&#39;");
  CHECK(EscapeHtml("tab\tnew\nline") == "tab\tnew\nline");
  CHECK(EscapeHtml(std::string("nul\0bell\a", 9)) == "nul\xEF\xBF\xBD" "bell\xEF\xBF\xBD");
  CHECK(EscapeHtml("z_eff 150 mm") == "z_eff 150 mm");
}

TEST_CASE("RunReportHtml escapes the scene, warnings and provenance, and draws finite terms") {
  RunReport report;
  ResultRecord& r = report.result;
  r.scene_name = "<script>alert(1)</script>";
  r.scene_toml = "name = \"</pre><img src=x>\"\n";
  r.input_path = "run&co.h5";
  r.warnings = {"channel <z1>: light & \"more\" leaves the ROI"};
  r.provenance.command_line = "nlcs run 'a<b>.toml'";
  r.algorithm = "gs";
  r.termination = "iterations";
  r.final_cost = std::numeric_limits<double>::quiet_NaN();
  r.zernike_waves = {0.0, 0.1, -0.2, std::numeric_limits<double>::infinity(), 0.05};
  report.pictures.push_back({"retrieved.png", "phase <rad>", "\x89PNG"});
  const std::string page = RunReportHtml(report);
  CHECK(page.find("<script") == std::string::npos);
  CHECK(page.find("<img src=x>") == std::string::npos);
  CHECK(page.find("&lt;script&gt;alert(1)&lt;/script&gt;") != std::string::npos);
  CHECK(page.find("&lt;/pre&gt;&lt;img src=x&gt;") != std::string::npos);
  CHECK(page.find("channel &lt;z1&gt;: light &amp; &quot;more&quot; leaves the ROI") != std::string::npos);
  CHECK(page.find("run&amp;co.h5") != std::string::npos);
  CHECK(page.find("nlcs run &#39;a&lt;b&gt;.toml&#39;") != std::string::npos);
  CHECK(page.find("-&gt; n/a") != std::string::npos);  // the NaN final cost
  // Noll 2, 3 and 5 get bars; the infinite Noll 4 none.
  CHECK(Count(page, "class='bar'") == 3);
  CHECK(page.find("<title>Z4") == std::string::npos);
  // The picture is embedded, its caption escaped.
  CHECK(page.find("src='data:image/png;base64,iVBORw=='") != std::string::npos);
  CHECK(page.find("phase &lt;rad&gt;") != std::string::npos);
  CHECK(Count(page, "<section id=") == 8);
}

}  // namespace
}  // namespace nlcs
