// The SurgeFront node: a simulated dam break against Martin and Moyce's
// measurements (1952, docs/validation.md): the surge front (their Table 2) and
// the residual column height at the wall (Table 6), with a start delay for the
// gate's opening.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "spillway/common/param_builders.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"

namespace spillway::sph {

namespace {

using nodes::bool_param;
using nodes::file_param;
using nodes::float_param;

std::string fmt(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return {};
  const auto b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) out.push_back(trim(field));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

bool parse_number(const std::string& text, double& value) {
  if (text.empty()) return false;
  std::size_t used = 0;
  try {
    value = std::stod(text, &used);
  } catch (const std::exception&) {
    return false;
  }
  return used == text.size() && std::isfinite(value);
}

struct ReferencePoint {
  double T = 0.0;
  double value = 0.0;
};

/// The rows of `series` in a CSV with the columns series, T, value (any order;
/// lines starting with # and blank lines are skipped). Throws NodeError naming
/// the file and line of a malformed row, or naming the file and the series it
/// has when it has no row of `series` (`missing_hint`: what to do then).
std::vector<ReferencePoint> read_reference(const std::string& path, const std::string& series,
                                           const std::string& missing_hint) {
  std::ifstream in(path);
  if (!in) throw NodeError("cannot read the reference file " + path, "check the 'reference' path");
  const std::string hint = "the reference is a CSV with the header 'series,T,value' and rows such as 'front,0.41,1.11' "
                           "(lines starting with # are comments)";
  std::string line;
  int line_no = 0;
  int i_series = -1, i_T = -1, i_value = -1;
  std::size_t columns = 0;
  std::vector<ReferencePoint> out;
  std::set<std::string> seen;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    const auto fields = split_csv(t);
    const std::string where = path + ":" + std::to_string(line_no);
    if (i_series < 0) {
      for (std::size_t k = 0; k < fields.size(); ++k) {
        if (fields[k] == "series") i_series = static_cast<int>(k);
        if (fields[k] == "T") i_T = static_cast<int>(k);
        if (fields[k] == "value") i_value = static_cast<int>(k);
      }
      if (i_series < 0 || i_T < 0 || i_value < 0) {
        throw NodeError(where + ": the header '" + t + "' lacks the column series, T or value", hint);
      }
      columns = fields.size();
      continue;
    }
    if (fields.size() != columns) {
      throw NodeError(where + ": " + std::to_string(fields.size()) + " fields where the header has " +
                          std::to_string(columns) + " ('" + t + "')",
                      hint);
    }
    ReferencePoint p;
    if (!parse_number(fields[static_cast<std::size_t>(i_T)], p.T) ||
        !parse_number(fields[static_cast<std::size_t>(i_value)], p.value)) {
      throw NodeError(where + ": T and value must be finite numbers ('" + t + "')", hint);
    }
    const std::string& s = fields[static_cast<std::size_t>(i_series)];
    seen.insert(s);
    if (s == series) out.push_back(p);
  }
  if (i_series < 0) throw NodeError(path + ": no header line (the file is empty or all comments)", hint);
  if (out.empty()) {
    std::string found;
    for (const auto& s : seen) found += (found.empty() ? "" : ", ") + s;
    throw NodeError(path + ": no rows of series '" + series + "' (series found: " + (found.empty() ? "none" : found) +
                        ")",
                    missing_hint);
  }
  std::sort(out.begin(), out.end(), [](const ReferencePoint& a, const ReferencePoint& b) { return a.T < b.T; });
  return out;
}

/// A simulated quantity against time, one value per frame (t increasing).
struct TimeSeries {
  const std::vector<double>& t;
  const std::vector<double>& value;
};

/// The simulated value at time `t`, linear between frames. Before the first
/// frame: the first frame's (the initial state); past the last: the last's
/// (only within rounding, as the frames are checked to reach every point).
double value_at(const TimeSeries& s, double t) {
  const auto it = std::lower_bound(s.t.begin(), s.t.end(), t);
  if (it == s.t.end()) return s.value.back();
  if (it == s.t.begin()) return s.value.front();
  const std::size_t j = static_cast<std::size_t>(it - s.t.begin());
  const double w = (t - s.t[j - 1]) / (s.t[j] - s.t[j - 1]);
  return (1.0 - w) * s.value[j - 1] + w * s.value[j];
}

/// A reference series against the simulated one at one start delay.
struct Comparison {
  std::vector<double> T, reference, simulated;
  double sum_sq = 0.0;   ///< sum of (simulated - reference)^2
  double rms = 0.0;      ///< sqrt(mean of (simulated - reference)^2) / mean(reference)
  double max_rel = 0.0;  ///< max of |simulated - reference| / |reference|
};

/// The simulation against `reference` (whose T is t * T_per_t) when the
/// simulation's clock leads the experiment's by `delay` seconds: the reference
/// point at time t is compared with the simulation at t - delay.
Comparison compare(const std::vector<ReferencePoint>& reference, double T_per_t, const TimeSeries& sim, double delay) {
  Comparison c;
  double sum_ref = 0.0;
  for (const auto& p : reference) {
    const double v = value_at(sim, p.T / T_per_t - delay);
    c.T.push_back(p.T);
    c.reference.push_back(p.value);
    c.simulated.push_back(v);
    c.sum_sq += (v - p.value) * (v - p.value);
    sum_ref += p.value;
    c.max_rel = std::max(c.max_rel, std::abs(v - p.value) / std::abs(p.value));
  }
  const double n = static_cast<double>(reference.size());
  c.rms = std::sqrt(c.sum_sq / n) / (sum_ref / n);
  return c;
}

/// The delay in [0, d_max] with the least squared error of compare(). Between
/// the delays at which a reference time minus the delay crosses a frame time
/// (or the first frame's), every simulated value is linear in the delay, so
/// the squared error is a quadratic: each such piece is minimised exactly (its
/// ends and, where it curves up, its vertex), and the least of all wins (on a
/// tie the smaller delay). Deterministic, and no local minimum is missed.
double best_delay(const std::vector<ReferencePoint>& reference, double T_per_t, const TimeSeries& sim, double d_max) {
  std::vector<double> knots = {0.0, d_max};
  for (const auto& p : reference) {
    for (const double t_frame : sim.t) {
      const double d = p.T / T_per_t - t_frame;
      if (d > 0.0 && d < d_max) knots.push_back(d);
    }
  }
  std::sort(knots.begin(), knots.end());
  knots.erase(std::unique(knots.begin(), knots.end()), knots.end());
  const auto sse = [&](double d) { return compare(reference, T_per_t, sim, d).sum_sq; };
  double best = 0.0, best_sse = sse(0.0);
  const auto consider = [&](double d, double e) {
    if (e < best_sse) {
      best = d;
      best_sse = e;
    }
  };
  for (std::size_t k = 0; k + 1 < knots.size(); ++k) {
    const double d0 = knots[k], d1 = knots[k + 1], mid = 0.5 * (d0 + d1);
    const double f0 = sse(d0), f1 = sse(d1), fm = sse(mid);
    // On the piece, with d = mid + s (d1 - d0) / 2: f = fm + s (f1 - f0) / 2 + s^2 (f0 + f1 - 2 fm) / 2.
    const double curvature = f0 + f1 - 2.0 * fm;
    if (curvature > 0.0) {
      const double s = (f0 - f1) / (2.0 * curvature);
      if (std::abs(s) < 1.0) {
        const double d = mid + 0.5 * s * (d1 - d0);
        consider(d, sse(d));
      }
    }
    consider(d1, f1);
  }
  return best;
}

/// The comparison as a table: T, then the reference's and the simulation's values.
std::shared_ptr<Table> comparison_table(const Comparison& c, const std::string& reference_name,
                                        const std::string& simulated_name) {
  auto table = std::make_shared<Table>();
  table->add("T", c.T);
  table->add(reference_name, c.reference);
  table->add(simulated_name, c.simulated);
  return table;
}

/// The leading particle centre's x over the particles below z_top (-inf if none).
double leading_x(const Particles& f, double z_top) {
  double x_max = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < f.size(); ++i) {
    const auto x = f.absolute_position(i);
    if (x[2] < z_top) x_max = std::max(x_max, x[0]);
  }
  return x_max;
}

/// The highest particle centre's z over the particles with x < x_strip (-inf if none).
/// The top of the water standing in the strip x < x_strip: the highest particle centre reached from the lowest
/// through gaps (in z) of at most `max_gap`, so that a droplet falling back over the column is not its top.
double highest_z(const Particles& f, double x_strip, double max_gap) {
  std::vector<double> z;
  for (std::size_t i = 0; i < f.size(); ++i) {
    const auto x = f.absolute_position(i);
    if (x[0] < x_strip) z.push_back(x[2]);
  }
  if (z.empty()) return -std::numeric_limits<double>::infinity();
  std::sort(z.begin(), z.end());
  double top = z.front();
  for (const double zi : z) {
    if (zi - top > max_gap) break;
    top = zi;
  }
  return top;
}

const char* const kFrontMissing = "add the surge-front rows as 'front,T,Z', or point 'reference' at the right file";
const char* const kHeightMissing =
    "add Table 6's rows as 'height,T,H' (T = t sqrt(g/a), H = eta/(n^2 a)), point 'reference' at a file that has "
    "them, or set compare_height: false to compare the surge front only";

}  // namespace

/// A dam break against Martin and Moyce's measurements in their dimensionless form: the surge front and the
/// residual column height at the wall.
class SurgeFront final : public Node {
 public:
  explicit SurgeFront(const Params& p) : params_(p) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "SurgeFront";
    s.category = "sph";
    s.version = "2";
    s.doc = doc();
    s.inputs = {PortSpec{"frames", ParticleFrames::type(), "the dam break's particle frames (SPHSolver)", false}};
    s.outputs = {
        PortSpec{"front", Table::type(), "T, Z_reference, Z_simulated at the front's reference points in range, at "
                                         "start_delay", false},
        PortSpec{"height", Table::type(), "T, H_reference, H_simulated at the height's reference points in range, at "
                                          "start_delay (no rows when compare_height is false)", false},
        PortSpec{"trajectory", Table::type(), "frame, t, T, Z, T_height, H of every frame (not delayed)", false}};
    s.params = params();
    s.check = check;
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto frames = ctx.input_as<ParticleFrames>("frames");
    const double a = params_.get_float("column_width");
    const double g = params_.get_float("g");
    const Scales scales{std::sqrt(2.0 * g / a), std::sqrt(g / a)};
    const std::vector<ReferencePoint> front_ref = reference_in_range("front", "t_min_T", "t_max_T", kFrontMissing);
    const bool with_height = params_.get_bool("compare_height");
    const std::vector<ReferencePoint> height_ref =
        with_height ? reference_in_range("height", "height_t_min_T", "height_t_max_T", kHeightMissing)
                    : std::vector<ReferencePoint>{};
    check_frames(*frames, scales, height_ref);
    const Trajectory trajectory = trajectories(*frames, a, scales);
    const TimeSeries Z{trajectory.t, trajectory.Z}, H{trajectory.t, trajectory.H};
    const double delay = params_.get_float("start_delay");
    const double best = best_delay(front_ref, scales.front, Z, params_.get_float("best_delay_max"));
    const Comparison front = compare(front_ref, scales.front, Z, delay);
    ctx.metric("rms_error", front.rms);
    ctx.metric("max_error", front.max_rel);
    ctx.metric("points", static_cast<double>(front_ref.size()));
    ctx.metric("Z_final", trajectory.Z.back());
    ctx.metric("rms_error_zero_delay", compare(front_ref, scales.front, Z, 0.0).rms);
    ctx.metric("front_best_delay", best);
    ctx.metric("rms_error_at_best_delay", compare(front_ref, scales.front, Z, best).rms);
    ctx.metric("H_final", trajectory.H.back());
    Comparison height;
    if (with_height) height = compare_height(ctx, height_ref, scales.height, H, delay, best);
    ctx.set_output("front", comparison_table(front, "Z_reference", "Z_simulated"));
    ctx.set_output("height", comparison_table(height, "H_reference", "H_simulated"));
    ctx.set_output("trajectory", trajectory_table(trajectory));
  }

 private:
  /// T per second of the two tables: Table 2's T = t sqrt(2 g / a), Table 6's T = t sqrt(g / a).
  struct Scales {
    double front = 0.0;
    double height = 0.0;
  };

  /// Every frame's front and residual column height.
  struct Trajectory {
    std::vector<double> frame, t, T, Z, T_height, H;
  };

  static std::string doc() {
    return "A dam break against Martin and Moyce's measurements (1952): the surge front (Table 2) and the residual "
           "column height at the wall (Table 6). For each frame: the front is the leading particle centre plus "
           "`particle_radius`, over the particles below floor_z + tongue_height (splashes above the tongue do not "
           "count): Z = (x_front - wall_x) / a, T = t sqrt(2 g / a), a = `column_width`; the residual height eta is "
           "the top of the water standing at the wall plus `particle_radius`, minus floor_z: the highest particle "
           "centre reached from the lowest through vertical gaps of at most 4 x particle_radius (two spacings; a "
           "droplet above a wider gap is not the column), over the particles whose centre is "
           "within `height_strip` of the wall (x - wall_x < height_strip; none there: eta = 0): H = eta / "
           "column_height (Table 6's eta / (n^2 a)), T_height = t sqrt(g / a) (Table 6's time scale). The points of "
           "the reference's `front` series with t_min_T <= T <= t_max_T and, when compare_height is true, of its "
           "`height` series with height_t_min_T <= T <= height_t_max_T are compared with the simulation, which is "
           "interpolated linearly between frames; the frames must reach t_max_T and the last height point compared. "
           "start_delay: the experiment's clock starts at the gate's release, and the gate's opening delays the "
           "water, so the reference point at time t is compared with the simulation at t - start_delay (where "
           "t - start_delay is before the first frame, with the first frame's value: the initial state). "
           "Outputs the tables `front` (T, Z_reference, Z_simulated) and `height` (T, H_reference, H_simulated), "
           "both at start_delay, and `trajectory` (one row per frame, not delayed: frame, t, T, Z, T_height, H). "
           "Metrics, at start_delay: rms_error = sqrt(mean((Z_simulated - Z_reference)^2)) / mean(Z_reference) (the "
           "RMS error as a fraction of the mean Z), max_error = max |Z_simulated - Z_reference| / Z_reference, and "
           "height_rms_error and height_max_error, the same for H; at zero delay: rms_error_zero_delay and "
           "height_rms_error_zero_delay; front_best_delay, the delay in [0, best_delay_max] with the least front RMS "
           "error (an exact search over the piecewise-quadratic squared error; the height series is not fitted), "
           "with rms_error_at_best_delay and height_rms_error_at_front_best_delay (the height series at the front's "
           "delay); points and height_points (reference points compared), Z_final and H_final (at the last frame). "
           "With compare_height false the height series is neither read nor compared: no height_* metrics, and the "
           "`height` table has no rows.";
  }

  static std::vector<ParamSpec> params() {
    return {
        file_param("reference", "CSV with columns series, T, value; the rows of series 'front' are Z against T, those "
                                "of series 'height' H against T_height (graphs/validation/martin_moyce_1952.csv)"),
        float_param("column_width", std::nullopt, "m", "a: the width of the water column at release", 1e-9),
        float_param("column_height", 0.0, "m", "n^2 a: the height of the water column at release, for H = eta / "
                    "column_height; 0 = 2 x column_width (n^2 = 2)", 0.0),
        float_param("wall_x", 0.0, "m", "x of the inner face of the wall the column stands against"),
        float_param("particle_radius", std::nullopt, "m", "the solver's particle_radius: the front is the leading "
                    "particle centre + this, eta the highest particle centre + this", 0.0),
        float_param("floor_z", 0.0, "m", "z of the floor's inner face"),
        float_param("tongue_height", 0.0, "m", "only particles with z < floor_z + tongue_height count for the front; "
                    "0 = a / 2", 0.0),
        float_param("height_strip", 0.0, "m", "only particles with x - wall_x < height_strip count for eta; 0 = 4 x "
                    "particle_radius: two particle spacings, the two particle columns nearest the wall (the strip's edge "
                    "midway between the second and third at release), so that eta does not hang on the particles "
                    "against the wall alone, which can lag the next column", 0.0),
        float_param("g", 9.81, "m/s^2", "gravity, for T = t sqrt(2 g / a) and T_height = t sqrt(g / a)", 1e-9),
        float_param("t_min_T", 0.4, "", "first T of the front compared", 0.0),
        float_param("t_max_T", 3.3, "", "last T of the front compared; the frames must reach it", 0.0),
        bool_param("compare_height", true, "compare the residual column height with the reference's 'height' series "
                   "(an error when the reference has none); false: the front only"),
        float_param("height_t_min_T", 0.5, "", "first T_height of the height series compared", 0.0),
        float_param("height_t_max_T", 7.5, "", "last T_height of the height series compared; the frames must reach the "
                    "last point compared (Table 6: T_height = 7.40, t = 0.747 s at a = 0.1 m)", 0.0),
        float_param("start_delay", 0.0, "s", "the simulation's lead on the experiment's clock: the reference at time t "
                    "is compared with the simulation at t - start_delay", 0.0),
        float_param("best_delay_max", 0.1, "s", "front_best_delay is searched in [0, best_delay_max]", 0.0),
    };
  }

  static std::vector<ParamProblem> check(const NodeCheckContext& c) {
    std::vector<ParamProblem> problems;
    if (!(c.params.get_float("t_max_T") > c.params.get_float("t_min_T"))) {
      problems.push_back({"t_max_T", "t_max_T must be greater than t_min_T", "set the T range to compare, e.g. 0.4 to 3.3"});
    }
    if (!(c.params.get_float("height_t_max_T") > c.params.get_float("height_t_min_T"))) {
      problems.push_back({"height_t_max_T", "height_t_max_T must be greater than height_t_min_T",
                          "set the T_height range to compare, e.g. 0.5 to 7.5"});
    }
    if (c.params.get_float("height_strip") == 0.0 && c.params.get_float("particle_radius") == 0.0) {
      problems.push_back({"height_strip", "height_strip 0 means 4 x particle_radius, and particle_radius is 0",
                          "set particle_radius to the solver's, or height_strip to the strip's width in metres"});
    }
    return problems;
  }

  /// The reference points of `series` with params t_min <= T <= t_max.
  std::vector<ReferencePoint> reference_in_range(const std::string& series, const std::string& t_min,
                                                 const std::string& t_max, const std::string& missing_hint) const {
    const double T_min = params_.get_float(t_min);
    const double T_max = params_.get_float(t_max);
    const std::vector<ReferencePoint> all = read_reference(params_.get_string("reference"), series, missing_hint);
    std::vector<ReferencePoint> reference;
    for (const auto& p : all)
      if (p.T >= T_min && p.T <= T_max) reference.push_back(p);
    if (reference.empty()) {
      throw NodeError("no reference point of series '" + series + "' has " + fmt(T_min) + " <= T <= " + fmt(T_max) +
                          " (the file's T run from " + fmt(all.front().T) + " to " + fmt(all.back().T) + ")",
                      "widen " + t_min + "/" + t_max);
    }
    return reference;
  }

  /// The frames are not empty and reach t_max_T and the last height point compared.
  void check_frames(const ParticleFrames& frames, const Scales& scales, const std::vector<ReferencePoint>& height) const {
    if (frames.size() == 0) {
      throw NodeError("the frame sequence is empty", "connect the frames of an SPHSolver that simulates the dam break");
    }
    const double t_last = frames.start_time() + static_cast<double>(frames.size() - 1) / frames.fps();
    const double T_max = params_.get_float("t_max_T");
    const double t_front = T_max / scales.front;
    const double T_height = height.empty() ? 0.0 : height.back().T;
    const double t_height = T_height / scales.height;
    const std::string height_alternatives = ", lower height_t_max_T, or set compare_height: false";
    if (t_last * scales.front < T_max * (1.0 - 1e-9)) {
      std::string hint = "simulate until at least t = " + fmt(t_front) + " s (the SPHSolver's duration), or lower t_max_T";
      if (t_height > t_front) {
        hint += "; the height series needs t = " + fmt(t_height) + " s (its last point compared, T_height = " +
                fmt(T_height) + "): simulate that long" + height_alternatives;
      }
      throw NodeError("the frames end at t = " + fmt(t_last) + " s (T = " + fmt(t_last * scales.front) +
                          "), before t_max_T = " + fmt(T_max),
                      hint);
    }
    if (!height.empty() && t_last * scales.height < T_height * (1.0 - 1e-9)) {
      throw NodeError("the frames end at t = " + fmt(t_last) + " s (T_height = " + fmt(t_last * scales.height) +
                          "), before the last point of the height series compared, T_height = " + fmt(T_height),
                      "simulate until at least t = " + fmt(t_height) + " s (the SPHSolver's duration)" +
                          height_alternatives);
    }
  }

  /// Z and H in every frame.
  Trajectory trajectories(const ParticleFrames& frames, double a, const Scales& scales) const {
    const double wall_x = params_.get_float("wall_x");
    const double r = params_.get_float("particle_radius");
    const double floor_z = params_.get_float("floor_z");
    const double tongue = params_.get_float("tongue_height") > 0.0 ? params_.get_float("tongue_height") : 0.5 * a;
    const double strip = params_.get_float("height_strip") > 0.0 ? params_.get_float("height_strip") : 4.0 * r;
    const double column = params_.get_float("column_height") > 0.0 ? params_.get_float("column_height") : 2.0 * a;
    const double z_top = floor_z + tongue;
    Trajectory out;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const Particles& f = frames.frame(k);
      const double t = frames.start_time() + static_cast<double>(k) / frames.fps();
      const double x_front = leading_x(f, z_top);
      if (!std::isfinite(x_front)) {
        throw NodeError("frame " + std::to_string(k) + " (t = " + fmt(t) + " s) has no particle below z = " + fmt(z_top) +
                            " (" + std::to_string(f.size()) + " particles in all)",
                        "check floor_z and tongue_height against the scene (the tongue is the water on the floor)");
      }
      // Gaps up to two spacings (4r) belong to the column; a wider one separates a droplet from it.
      const double z_column = highest_z(f, wall_x + strip, 4.0 * std::max(r, 1e-12));
      const double eta = std::isfinite(z_column) ? std::max(0.0, z_column + r - floor_z) : 0.0;
      out.frame.push_back(static_cast<double>(k));
      out.t.push_back(t);
      out.T.push_back(t * scales.front);
      out.Z.push_back((x_front + r - wall_x) / a);
      out.T_height.push_back(t * scales.height);
      out.H.push_back(eta / column);
    }
    return out;
  }

  /// The height series at start_delay, at zero delay and at the front's best delay: its metrics.
  static Comparison compare_height(ComputeContext& ctx, const std::vector<ReferencePoint>& reference, double T_per_t,
                                   const TimeSeries& H, double delay, double front_best_delay) {
    Comparison height = compare(reference, T_per_t, H, delay);
    ctx.metric("height_rms_error", height.rms);
    ctx.metric("height_max_error", height.max_rel);
    ctx.metric("height_points", static_cast<double>(reference.size()));
    ctx.metric("height_rms_error_zero_delay", compare(reference, T_per_t, H, 0.0).rms);
    ctx.metric("height_rms_error_at_front_best_delay", compare(reference, T_per_t, H, front_best_delay).rms);
    return height;
  }

  static std::shared_ptr<Table> trajectory_table(const Trajectory& trajectory) {
    auto table = std::make_shared<Table>();
    table->add("frame", trajectory.frame);
    table->add("t", trajectory.t);
    table->add("T", trajectory.T);
    table->add("Z", trajectory.Z);
    table->add("T_height", trajectory.T_height);
    table->add("H", trajectory.H);
    return table;
  }

  Params params_;
};

SPILLWAY_REGISTER_NODE(SurgeFront);

}  // namespace spillway::sph
