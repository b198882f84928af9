// The SurgeFront node: the dam-break surge front of a simulation against a
// measured one (Martin and Moyce 1952, docs/validation.md).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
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
  double Z = 0.0;
};

/// The rows of `series` in a CSV with the columns series, T, value (any order;
/// lines starting with # and blank lines are skipped). Throws NodeError naming
/// the file and line of a malformed row.
std::vector<ReferencePoint> read_reference(const std::string& path, const std::string& series) {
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
        !parse_number(fields[static_cast<std::size_t>(i_value)], p.Z)) {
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
                    "add the surge-front rows as 'front,T,Z', or point 'reference' at the right file");
  }
  std::sort(out.begin(), out.end(), [](const ReferencePoint& a, const ReferencePoint& b) { return a.T < b.T; });
  return out;
}

}  // namespace

/// The surge front of a dam break, in Martin and Moyce's dimensionless form, against their measurements.
class SurgeFront final : public Node {
 public:
  explicit SurgeFront(const Params& p) : params_(p) {}

  static NodeSpec spec() {
    NodeSpec s;
    s.type = "SurgeFront";
    s.category = "sph";
    s.version = "1";
    s.doc =
        "The surge front of a dam break against a measured one (Martin and Moyce 1952, Table 2). For each frame, "
        "the front is the leading particle centre plus `particle_radius`, over the particles below "
        "floor_z + tongue_height (splashes above the tongue do not count): Z = (x_front - wall_x) / a and "
        "T = t sqrt(2 g / a), a = `column_width`. For each point of the reference's `front` series with "
        "t_min_T <= T <= t_max_T, the simulated Z is interpolated linearly between frames. Outputs the table "
        "`front` (T, Z_reference, Z_simulated) and the table `trajectory` (one row per frame: frame, t, T, Z). "
        "Metrics: rms_error = sqrt(mean((Z_simulated - Z_reference)^2)) / mean(Z_reference) (the RMS error as a "
        "fraction of the mean Z), max_error = max |Z_simulated - Z_reference| / Z_reference, points (reference "
        "points compared), Z_final (Z at the last frame).";
    s.inputs = {PortSpec{"frames", ParticleFrames::type(), "the dam break's particle frames (SPHSolver)", false}};
    s.outputs = {PortSpec{"front", Table::type(), "T, Z_reference, Z_simulated at the reference points in range", false},
                 PortSpec{"trajectory", Table::type(), "frame, t, T, Z of every frame", false}};
    s.params = {
        file_param("reference", "CSV with columns series, T, value; the rows of series 'front' are Z against T "
                                "(graphs/validation/martin_moyce_1952.csv)"),
        float_param("column_width", std::nullopt, "m", "a: the width of the water column at release", 1e-9),
        float_param("wall_x", 0.0, "m", "x of the inner face of the wall the column stands against"),
        float_param("particle_radius", std::nullopt, "m", "the solver's particle_radius: the front is the leading "
                    "particle centre + this", 0.0),
        float_param("floor_z", 0.0, "m", "z of the floor's inner face"),
        float_param("tongue_height", 0.0, "m", "only particles with z < floor_z + tongue_height count; 0 = a / 2", 0.0),
        float_param("g", 9.81, "m/s^2", "gravity, for T = t sqrt(2 g / a)", 1e-9),
        float_param("t_min_T", 0.4, "", "first T compared", 0.0),
        float_param("t_max_T", 3.3, "", "last T compared; the frames must reach it", 0.0),
    };
    s.check = [](const NodeCheckContext& c) {
      std::vector<ParamProblem> problems;
      if (!(c.params.get_float("t_max_T") > c.params.get_float("t_min_T"))) {
        problems.push_back({"t_max_T", "t_max_T must be greater than t_min_T", "set the T range to compare, e.g. 0.4 to 3.3"});
      }
      return problems;
    };
    return s;
  }

  void compute(ComputeContext& ctx) override {
    const auto frames = ctx.input_as<ParticleFrames>("frames");
    const double a = params_.get_float("column_width");
    const double T_per_t = std::sqrt(2.0 * params_.get_float("g") / a);
    const std::vector<ReferencePoint> reference = reference_in_range();
    check_frames(*frames, T_per_t);
    Trajectory trajectory = front_trajectory(*frames, a, T_per_t);
    auto front = compare_front(ctx, reference, trajectory);
    auto trajectory_table = std::make_shared<Table>();
    trajectory_table->add("frame", std::move(trajectory.frame));
    trajectory_table->add("t", std::move(trajectory.t));
    trajectory_table->add("T", std::move(trajectory.T));
    trajectory_table->add("Z", std::move(trajectory.Z));
    ctx.set_output("front", front);
    ctx.set_output("trajectory", trajectory_table);
  }

 private:
  /// The front in every frame: frame, t, T and Z columns.
  struct Trajectory {
    std::vector<double> frame, t, T, Z;
  };

  /// The reference points of series 'front' with t_min_T <= T <= t_max_T.
  std::vector<ReferencePoint> reference_in_range() const {
    const double T_min = params_.get_float("t_min_T");
    const double T_max = params_.get_float("t_max_T");
    const std::vector<ReferencePoint> all = read_reference(params_.get_string("reference"), "front");
    std::vector<ReferencePoint> reference;
    for (const auto& p : all)
      if (p.T >= T_min && p.T <= T_max) reference.push_back(p);
    if (reference.empty()) {
      throw NodeError("no reference point of series 'front' has " + fmt(T_min) + " <= T <= " + fmt(T_max) +
                          " (the file's T run from " + fmt(all.front().T) + " to " + fmt(all.back().T) + ")",
                      "widen t_min_T/t_max_T");
    }
    return reference;
  }

  /// The frames are not empty and reach t_max_T.
  void check_frames(const ParticleFrames& frames, double T_per_t) const {
    const double T_max = params_.get_float("t_max_T");
    if (frames.size() == 0) {
      throw NodeError("the frame sequence is empty", "connect the frames of an SPHSolver that simulates the dam break");
    }
    const double t_last = frames.start_time() + static_cast<double>(frames.size() - 1) / frames.fps();
    const double t_needed = T_max / T_per_t;
    if (t_last * T_per_t < T_max * (1.0 - 1e-9)) {
      throw NodeError("the frames end at t = " + fmt(t_last) + " s (T = " + fmt(t_last * T_per_t) +
                          "), before t_max_T = " + fmt(T_max),
                      "simulate until at least t = " + fmt(t_needed) + " s (the SPHSolver's duration), or lower t_max_T");
    }
  }

  Trajectory front_trajectory(const ParticleFrames& frames, double a, double T_per_t) const {
    const double wall_x = params_.get_float("wall_x");
    const double r = params_.get_float("particle_radius");
    const double tongue = params_.get_float("tongue_height") > 0.0 ? params_.get_float("tongue_height") : 0.5 * a;
    const double z_top = params_.get_float("floor_z") + tongue;
    Trajectory out;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const Particles& f = frames.frame(k);
      double x_max = -std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < f.size(); ++i) {
        const auto x = f.absolute_position(i);
        if (x[2] < z_top) x_max = std::max(x_max, x[0]);
      }
      const double t = frames.start_time() + static_cast<double>(k) / frames.fps();
      if (!std::isfinite(x_max)) {
        throw NodeError("frame " + std::to_string(k) + " (t = " + fmt(t) + " s) has no particle below z = " + fmt(z_top) +
                            " (" + std::to_string(f.size()) + " particles in all)",
                        "check floor_z and tongue_height against the scene (the tongue is the water on the floor)");
      }
      out.frame.push_back(static_cast<double>(k));
      out.t.push_back(t);
      out.T.push_back(t * T_per_t);
      out.Z.push_back((x_max + r - wall_x) / a);
    }
    return out;
  }

  /// The simulated Z interpolated at the reference T, the error metrics, and the `front` table.
  static std::shared_ptr<Table> compare_front(ComputeContext& ctx, const std::vector<ReferencePoint>& reference,
                                              const Trajectory& trajectory) {
    const std::vector<double>& T_col = trajectory.T;
    const std::vector<double>& Z_col = trajectory.Z;
    std::vector<double> Tr, Zr, Zs;
    double sum_sq = 0.0, sum_ref = 0.0, max_rel = 0.0;
    for (const auto& p : reference) {
      const auto it = std::lower_bound(T_col.begin(), T_col.end(), p.T);
      double z = 0.0;
      if (it == T_col.end()) {
        z = Z_col.back();  // within rounding of the last frame (checked above)
      } else if (it == T_col.begin()) {
        z = Z_col.front();
      } else {
        const std::size_t j = static_cast<std::size_t>(it - T_col.begin());
        const double w = (p.T - T_col[j - 1]) / (T_col[j] - T_col[j - 1]);
        z = (1.0 - w) * Z_col[j - 1] + w * Z_col[j];
      }
      Tr.push_back(p.T);
      Zr.push_back(p.Z);
      Zs.push_back(z);
      sum_sq += (z - p.Z) * (z - p.Z);
      sum_ref += p.Z;
      max_rel = std::max(max_rel, std::abs(z - p.Z) / std::abs(p.Z));
    }
    const double n = static_cast<double>(reference.size());
    ctx.metric("rms_error", std::sqrt(sum_sq / n) / (sum_ref / n));
    ctx.metric("max_error", max_rel);
    ctx.metric("points", n);
    ctx.metric("Z_final", Z_col.back());
    auto front = std::make_shared<Table>();
    front->add("T", std::move(Tr));
    front->add("Z_reference", std::move(Zr));
    front->add("Z_simulated", std::move(Zs));
    return front;
  }

  Params params_;
};

SPILLWAY_REGISTER_NODE(SurgeFront);

}  // namespace spillway::sph
