#include "design/optimize.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlopt.hpp>

#include "design/report.h"
#include "core/error.h"
#include "scene/layout.h"
#include "scene/parse.h"
#include "scene/text_edit.h"
#include "scene/units.h"

namespace nlcs {
namespace {

constexpr double kMm = 1e-3;

// Variables (mm): cube size, lens to first cube, one gap per cube, detector gap.
struct Problem {
  Scene base;
  double glass_index = 1.5;
  int evaluations = 0;

  int NumVariables() const { return static_cast<int>(base.splitter.gaps.size()) + 3; }

  Scene Apply(const double* x) const {
    Scene s = base;
    SplitterConfig& sp = s.splitter;
    sp.glass_index = glass_index;
    std::fill(sp.cube_sizes.begin(), sp.cube_sizes.end(), x[0] * kMm);
    sp.lens_to_first_cube = x[1] * kMm;
    for (size_t i = 0; i < sp.gaps.size(); ++i) sp.gaps[i] = x[2 + i] * kMm;
    sp.detector_gap = x[NumVariables() - 1] * kMm;
    return s;
  }
};

// The first channel whose plane a candidate puts where the layout refuses it
// (a Fresnel plane at the focus), or 0 if there is none. The planes are all
// the variables can break: OptimizeSplitter refuses up front what is fixed.
size_t RefusedChannel(const Scene& scene) {
  const std::vector<ChannelPlane> planes = ChannelPlanes(scene);
  for (size_t i = 0; i < planes.size(); ++i) {
    if (!ChannelPlaneAccepted(planes[i])) return i + 1;
  }
  return 0;
}

// Each constraint as (name, g) with g <= 0 when satisfied, in mm or relative units.
std::vector<ConstraintMargin> Constraints(const Scene& scene) {
  std::vector<ConstraintMargin> out;
  if (const size_t refused = RefusedChannel(scene); refused != 0) {
    out.push_back({Concat("valid geometry (channel ", refused, " at the focus)"), -1e3, ""});
    return out;
  }
  DesignReport report;
  report.layout = DeriveLayout(scene);
  const SensorLayout& L = report.layout;
  const auto& ch = L.channels;
  const DesignConfig& d = scene.design;
  for (size_t i = 0; i < ch.size(); ++i) {
    const double target = d.target_z_eff[i];
    const double z_eff = ch[i].optics.z_eff.value_or(std::numeric_limits<double>::max());
    out.push_back({Concat(ch[i].name, " z_eff within ", d.target_tolerance * 100, " % of ",
                          target * 1e3, " mm"),
                   d.target_tolerance - std::abs(z_eff - target) / std::abs(target), "relative"});
    const double scale = std::abs(ch[i].optics.scale.value_or(1e9));
    out.push_back({Concat(ch[i].name, " |S| <= ", d.max_scale), d.max_scale - scale, ""});
  }
  const DetectorConfig& det = scene.detector;
  const double px = det.pixel_pitch / kMm;
  std::vector<size_t> by_x(ch.size());
  for (size_t i = 0; i < ch.size(); ++i) by_x[i] = i;
  std::sort(by_x.begin(), by_x.end(), [&](size_t a, size_t b) { return ch[a].roi.x < ch[b].roi.x; });
  const Roi& first = ch[by_x.front()].roi;
  const Roi& last = ch[by_x.back()].roi;
  out.push_back({"ROIs on the chip (left)", first.x * px, "mm"});
  out.push_back({"ROIs on the chip (right)", (det.nx - last.x - last.size) * px, "mm"});
  for (size_t k = 1; k < by_x.size(); ++k) {
    const Roi& a = ch[by_x[k - 1]].roi;
    const Roi& b = ch[by_x[k]].roi;
    out.push_back({Concat("ROIs of ", ch[by_x[k - 1]].name, " and ", ch[by_x[k]].name, " apart"),
                   (b.x - a.x - a.size) * px, "mm"});
  }
  const double dof = DepthOfFocus(L);
  std::vector<double> z;
  for (const ChannelLayout& c : ch) z.push_back(c.reduced_length);
  std::sort(z.begin(), z.end());
  for (size_t k = 1; k < z.size(); ++k) {
    out.push_back({Concat("plane separation ", k, " >= depth of focus ", dof / kMm, " mm"),
                   (z[k] - z[k - 1] - dof) / kMm, "mm"});
  }
  // The beam must pass each cube with 20 % to spare: radius a |A| at the cube's entrance.
  const SplitterConfig& sp = scene.splitter;
  double t = sp.lens_to_first_cube;
  for (size_t i = 0; i < sp.cube_sizes.size(); ++i) {
    const double beam = 2 * L.pupil_radius * std::abs((FreeSpace(t) * L.lens).a);
    out.push_back({Concat("beam fits cube ", i + 1), (sp.cube_sizes[i] - 1.2 * beam) / kMm, "mm"});
    t += sp.cube_sizes[i] / sp.glass_index + sp.gaps[i];
  }
  return out;
}

double Volume(const Scene& scene) {
  if (RefusedChannel(scene) != 0) return std::numeric_limits<double>::infinity();
  return DeriveLayout(scene).footprint.volume;
}

double Objective(unsigned n, const double* x, double* grad, void* data) {
  (void)n;
  NLCS_CHECK(grad == nullptr, "COBYLA is derivative-free");
  auto* p = static_cast<Problem*>(data);
  ++p->evaluations;
  const double v = Volume(p->Apply(x));
  return std::isfinite(v) ? v / (kMm * kMm * kMm) : 1e12;  // mm^3
}

void ConstraintFunction(unsigned m, double* result, unsigned n, const double* x, double* grad,
                        void* data) {
  (void)n;
  NLCS_CHECK(grad == nullptr, "COBYLA is derivative-free");
  auto* p = static_cast<Problem*>(data);
  const std::vector<ConstraintMargin> c = Constraints(p->Apply(x));
  for (unsigned i = 0; i < m; ++i) {
    // NLopt wants g <= 0; an invalid geometry violates every constraint.
    result[i] = c.size() == m ? -c[i].margin : 1e3;
  }
}

std::string Termination(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "objective reached stopval";
    case nlopt::FTOL_REACHED: return "relative change of the volume below 1e-9";
    case nlopt::XTOL_REACHED: return "relative change of the variables below 1e-7";
    case nlopt::MAXEVAL_REACHED: return "evaluation limit (4000) reached";
    case nlopt::MAXTIME_REACHED: return "time limit reached";
    default: return Concat("NLopt result ", static_cast<int>(r));
  }
}

double WorstMargin(const std::vector<ConstraintMargin>& c, std::string* which) {
  double worst = std::numeric_limits<double>::infinity();
  for (const ConstraintMargin& m : c) {
    if (m.margin < worst) {
      worst = m.margin;
      if (which) *which = m.name;
    }
  }
  return worst;
}

}  // namespace

OptimizeSummary OptimizeSplitter(const Scene& scene) {
  if (scene.splitter.layout != SplitterConfig::Layout::kCascade) {
    throw InvalidArgument("--optimize works on a cascade splitter (splitter.layout = \"cascade\"); "
                          "explicit paths have no geometry to optimise");
  }
  if (scene.design.target_z_eff.size() != static_cast<size_t>(scene.splitter.num_channels)) {
    throw InvalidArgument(Concat("--optimize needs design.target_z_eff with one target per channel (",
                                 scene.splitter.num_channels, "), has ",
                                 scene.design.target_z_eff.size()));
  }
  // What no choice of cubes and gaps can change is refused here, so that a
  // candidate's layout fails only where its channel planes do.
  for (size_t i = 0; i < scene.splitter.kinds.size(); ++i) {
    if (scene.splitter.kinds[i] == ChannelKind::kFocal) {
      throw InvalidArgument(Concat("--optimize targets every channel's z_eff, and channel ", i + 1,
                                   " is focal (it has none): optimise a layout of Fresnel channels"));
    }
  }
  if (!scene.detector.rois.empty()) {
    throw InvalidArgument("--optimize moves every channel's ROI with its cube, and the scene pins "
                          "ROIs (detector.roi): remove them to optimise the splitter");
  }
  OptimizeSummary summary;
  summary.scene = scene;
  summary.volume_before = Volume(scene);
  std::vector<double> glasses = scene.design.glass_choices;
  if (glasses.empty()) glasses.push_back(scene.splitter.glass_index);

  double best_volume = std::numeric_limits<double>::infinity();
  double best_violation = -std::numeric_limits<double>::infinity();
  std::string worst_name;
  for (double n : glasses) {
    Problem p{scene, n};
    const int nv = p.NumVariables();
    const SplitterConfig& sp = scene.splitter;
    std::vector<double> x(nv);
    x[0] = *std::max_element(sp.cube_sizes.begin(), sp.cube_sizes.end()) / kMm;
    x[1] = sp.lens_to_first_cube / kMm;
    for (size_t i = 0; i < sp.gaps.size(); ++i) x[2 + i] = sp.gaps[i] / kMm;
    x[nv - 1] = sp.detector_gap / kMm;
    std::vector<double> lower(nv, 0.0), upper(nv, 1000.0);
    lower[0] = std::max(0.5, scene.design.min_cube_size / kMm);
    upper[0] = 100.0;
    lower[nv - 1] = 0.2;  // room for a cover glass and the mount
    for (int i = 0; i < nv; ++i) x[i] = std::clamp(x[i], lower[i], upper[i]);

    const size_t m = Constraints(p.Apply(x.data())).size();
    nlopt::opt opt(nlopt::LN_COBYLA, nv);
    opt.set_lower_bounds(lower);
    opt.set_upper_bounds(upper);
    opt.set_min_objective(Objective, &p);
    opt.add_inequality_mconstraint(ConstraintFunction, &p, std::vector<double>(m, 1e-9));
    opt.set_xtol_rel(1e-7);
    opt.set_ftol_rel(1e-9);
    opt.set_maxeval(4000);
    std::vector<double> step(nv, 1.0);
    opt.set_initial_step(step);
    double value = 0.0;
    nlopt::result result = nlopt::FAILURE;
    try {
      result = opt.optimize(x, value);
    } catch (const nlopt::roundoff_limited&) {
      result = nlopt::SUCCESS;  // x holds the best point found
    } catch (const std::exception& e) {
      throw Error(Concat("NLopt failed while optimising the splitter: ", e.what()));
    }
    summary.evaluations += p.evaluations;
    const Scene candidate = p.Apply(x.data());
    const std::vector<ConstraintMargin> margins = Constraints(candidate);
    std::string name;
    const double worst = WorstMargin(margins, &name);
    const bool feasible = worst >= -kMarginTolerance;
    const double volume = Volume(candidate);
    if ((feasible && (!summary.feasible || volume < best_volume)) ||
        (!summary.feasible && !feasible && worst > best_violation)) {
      summary.feasible = feasible;
      summary.scene = candidate;
      summary.volume_after = volume;
      summary.glass_index = n;
      summary.margins = margins;
      summary.termination = Termination(result);
      best_volume = feasible ? volume : best_volume;
      best_violation = worst;
      worst_name = name;
    }
  }
  if (summary.feasible) {
    summary.message = Concat("feasible layout found: splitter volume ", summary.volume_before * 1e6,
                             " -> ", summary.volume_after * 1e6, " cm^3 (glass n = ",
                             summary.glass_index, ")");
  } else {
    summary.message = Concat("no feasible layout: the best attempt still violates '", worst_name,
                             "' by ", -best_violation, "; relax design.target_tolerance, the "
                             "targets, design.max_scale or the detector size");
    summary.scene = scene;
  }
  return summary;
}

std::string OptimizedSceneText(const std::string& original, const std::string& origin,
                               const std::string& base_dir, const std::string& output_dir,
                               const std::vector<std::string>& overrides, const Scene& optimised) {
  std::vector<std::string> lines = SplitSceneLines(original);
  RebaseSceneIncludes(lines, origin, base_dir, output_dir);
  auto set = [&](const std::string& dotted, const std::string& value) {
    const size_t dot = dotted.rfind('.');
    const std::string table = dot == std::string::npos ? "" : dotted.substr(0, dot);
    const std::string key = dot == std::string::npos ? dotted : dotted.substr(dot + 1);
    if (ReplaceSceneValue(lines, origin, table, key, value)) return;
    if (table.empty()) {
      // A top-level key goes before the first table.
      size_t i = 0;
      while (i < lines.size() && SceneTableOf(lines[i]).empty() && TrimBlanks(lines[i]).rfind("[", 0) != 0) ++i;
      lines.insert(lines.begin() + i, key + " = " + value);
    } else {
      AddToSceneTable(lines, table, key + " = " + value + "   # set by nlcs design --optimize");
    }
  };
  for (const std::string& o : overrides) {
    const size_t eq = o.find('=');
    if (eq == std::string::npos) continue;  // LoadScene has refused it already
    set(TrimBlanks(o.substr(0, eq)), OverrideValueText(TrimBlanks(o.substr(eq + 1))));
  }
  const SplitterConfig& sp = optimised.splitter;
  auto length = [](double v) { return "\"" + FormatQuantity(v, Dimension::kLength) + "\""; };
  auto lengths = [&](const std::vector<double>& v) {
    std::string out = "[";
    for (size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + length(v[i]);
    return out + "]";
  };
  set("splitter.glass_index", FormatQuantity(sp.glass_index, Dimension::kDimensionless));
  // The optimiser gives every cube one edge: cube_size where the file gives one.
  if (!ReplaceSceneValue(lines, origin, "splitter", "cube_sizes", lengths(sp.cube_sizes))) {
    set("splitter.cube_size", length(sp.cube_sizes.empty() ? 0.0 : sp.cube_sizes.front()));
  }
  set("splitter.lens_to_first_cube", length(sp.lens_to_first_cube));
  set("splitter.gaps", lengths(sp.gaps));
  set("splitter.detector_gap", length(sp.detector_gap));
  const std::string text = JoinSceneLines(lines);

  const Scene back = ParseSceneText(text, origin, {}, output_dir, RoiRule::kReport);
  auto close = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(1.0, std::abs(b)); };
  const SplitterConfig& b = back.splitter;
  bool same = close(b.glass_index, sp.glass_index) && close(b.lens_to_first_cube, sp.lens_to_first_cube) &&
              close(b.detector_gap, sp.detector_gap) && b.gaps.size() == sp.gaps.size() &&
              b.cube_sizes.size() == sp.cube_sizes.size();
  for (size_t i = 0; same && i < sp.gaps.size(); ++i) same = close(b.gaps[i], sp.gaps[i]);
  for (size_t i = 0; same && i < sp.cube_sizes.size(); ++i) same = close(b.cube_sizes[i], sp.cube_sizes[i]);
  if (!same) {
    throw Error(Concat(origin, ": the optimised scene does not read back the optimised splitter (an "
                               "nlcs bug; please report it with the scene file)"));
  }
  return text;
}

}  // namespace nlcs
