// Calibration: fit constants of a robot description to facts by bounded least squares.
//
// PROBLEM. Parameters x (TOML paths into the description, with bounds); facts k, each an
// input position (actuator or joint values) and its expected image in another space. The
// residual of a fact is actual − expected, component by component: for a pose, the position
// error (in) and the rotation vector of R·R_expectedᵀ (deg, world frame); for a vector, the
// axis errors in the file's units. The cost is
//
//     C(x) = Σ_k Σ_c (w_kc · r_kc(x))²
//
// with weights w from the facts file (a weight of 0 records a residual without fitting it:
// the UPSarm's E has a 1.2° roll the paper does not print, docs/kinematics.md).
//
// METHOD. NLopt, bounded: LD_SLSQP (Kraft's sequential least squares QP) with the gradient
// by central differences, h = 1e-7·max(1, |x_i|), clipped to the bounds; or LN_BOBYQA
// (Powell's derivative-free trust region). Each evaluation rebuilds the robot from the
// modified TOML table (the model is immutable) and maps every fact; the wrist's direct
// kinematics is seeded with that fact's previous solution, and each robot shares the
// wrist's look-up table of the previous one when the wrist is unchanged, so the table is
// built only once. A fact whose map fails costs 1e6, which steers the fit back into the region
// where the mechanism closes.
//
// OUTPUT. The fitted values are written back into the description's text at the source
// positions of the fitted numbers (toml++ source regions), so comments and layout survive.
#include <nlopt.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "models.hpp"

namespace ups::kin {

using detail::Fields;

namespace {

struct ParamRef {
  std::string table_path;  // parent of the value ("kinematics.slider_crank")
  std::string key;         // key in the parent table
  int index = -1;          // array element, or -1
};

ParamRef split_key(const std::string& key) {
  ParamRef r;
  std::string k = key;
  if (!k.empty() && k.back() == ']') {
    auto open = k.rfind('[');
    if (open == std::string::npos) throw DescriptionError("calibration parameter \"" + key + "\": bad index");
    r.index = std::stoi(k.substr(open + 1, k.size() - open - 2));
    k = k.substr(0, open);
  }
  auto dot = k.rfind('.');
  if (dot == std::string::npos) r.key = k;
  else r.table_path = k.substr(0, dot), r.key = k.substr(dot + 1);
  return r;
}

toml::node* find_node(toml::table& root, const std::string& key) {
  toml::node_view<toml::node> v = toml::at_path(root, key);
  return v.node();
}

void set_value(toml::table& root, const ParamRef& p, const std::string& key, double value) {
  toml::table* parent = p.table_path.empty() ? &root : toml::at_path(root, p.table_path).as_table();
  if (!parent) throw DescriptionError("calibration parameter \"" + key + "\": no table " + p.table_path);
  if (p.index < 0) {
    if (!parent->contains(p.key)) throw DescriptionError("calibration parameter \"" + key + "\": not in the description");
    parent->insert_or_assign(p.key, value);
    return;
  }
  toml::array* arr = parent->get_as<toml::array>(p.key);
  if (!arr || p.index >= static_cast<int>(arr->size()))
    throw DescriptionError("calibration parameter \"" + key + "\": not in the description");
  arr->replace(arr->cbegin() + p.index, value);
}

std::string format_number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6f", v);
  std::string s = buf;
  while (s.size() > 1 && s.back() == '0' && s[s.size() - 2] != '.') s.pop_back();
  if (s == "-0.0") s = "0.0";
  return s;
}

// One evaluation context: the base table, the parameters, the facts, the seeds.
struct Evaluator {
  const CalibrationProblem& pb;
  toml::table base;
  std::vector<ParamRef> refs;
  std::vector<Vec> seeds;  // last joint solution per fact (wrist warm start)
  std::unique_ptr<Robot> last;  // the previous evaluation's robot (its tables are shared)
  int evaluations = 0;

  explicit Evaluator(const CalibrationProblem& p) : pb(p) {
    base = detail::parse_toml(p.description_text, p.description_source);
    for (const auto& par : p.parameters) {
      refs.push_back(split_key(par.key));
      toml::node* n = find_node(base, par.key);
      if (!n || !(n->is_number()))
        throw DescriptionError(p.facts_source + ": parameters: \"" + par.key + "\": expected a number in " +
                               p.description_source + ", found " + detail::describe(n));
    }
    seeds.resize(p.facts.size());
  }

  std::unique_ptr<Robot> robot(const std::vector<double>& x) const {
    toml::table t = base;
    for (std::size_t i = 0; i < x.size(); ++i) set_value(t, refs[i], pb.parameters[i].key, x[i]);
    return detail::build_robot(t, pb.description_source, last.get());
  }

  double cost(const std::vector<double>& x) {
    ++evaluations;
    std::unique_ptr<Robot> r;
    try {
      r = robot(x);
    } catch (const DescriptionError&) {
      return 1e12;
    }
    double c = 0;
    for (std::size_t k = 0; k < pb.facts.size(); ++k) {
      FactResidual fr;
      if (!residual(*r, pb.facts[k], &seeds[k], fr)) {
        c += 1e6;
        continue;
      }
      c += fr.weighted_norm * fr.weighted_norm;
    }
    last = std::move(r);
    return c;
  }

  static bool residual(const Robot& r, const CalibrationFact& f, Vec* seed, FactResidual& out);
};

bool Evaluator::residual(const Robot& r, const CalibrationFact& f, Vec* seed, FactResidual& out) {
  out.name = f.name;
  out.labels.clear(), out.units.clear(), out.residual.clear();
  out.weights = f.weights;
  Vec phi;
  if (f.input.space == Space::Actuator) {
    const Vec* s = (seed && seed->size() == r.num_joints()) ? seed : nullptr;
    KinResult k = r.direct(f.input.values, phi, s);
    if (!k) {
      out.status = k.status;
      return false;
    }
    if (seed) *seed = phi;
  } else {
    phi = f.input.values;
  }
  if (f.output == Space::Cartesian) {
    Pose T = r.forward(phi);
    Eigen::Vector3d dp = T.translation() - f.expected_pose.translation();
    Eigen::AngleAxisd aa(Eigen::Matrix3d(T.linear() * f.expected_pose.linear().transpose()));
    Eigen::Vector3d dr = rad2deg(aa.angle()) * aa.axis();
    const char* L[6] = {"x", "y", "z", "rx", "ry", "rz"};
    for (int i = 0; i < 6; ++i) {
      out.labels.push_back(L[i]);
      out.units.push_back(i < 3 ? "in" : "deg");
      out.residual.push_back(i < 3 ? dp[i] : dr[i - 3]);
    }
  } else {
    Vec v;
    if (f.output == Space::Actuator) {
      KinResult k = r.indirect(phi, v);
      if (!k) {
        out.status = k.status;
        return false;
      }
    } else {
      v = phi;
    }
    for (int i = 0; i < v.size(); ++i) {
      Unit u = f.output == Space::Actuator ? r.info().actuators[i].unit : r.info().joints[i].unit;
      out.labels.push_back(f.output == Space::Actuator ? r.info().actuators[i].name : r.info().joints[i].name);
      out.units.push_back(std::string(unit_name(u)));
      out.residual.push_back(to_external(u, v[i]) - to_external(u, f.expected[i]));
    }
  }
  double s = 0;
  for (std::size_t i = 0; i < out.residual.size(); ++i) {
    double w = i < out.weights.size() ? out.weights[i] : 1.0;
    s += w * w * out.residual[i] * out.residual[i];
  }
  out.weighted_norm = std::sqrt(s);
  out.status = KinStatus::Ok;
  return true;
}

std::vector<double> read_numbers(const Fields& f, const char* key) {
  const toml::array& a = f.array(key);
  std::vector<double> v;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const toml::node& e = *a.get(i);
    if (!e.is_number()) f.fail(key, "an array of numbers", "an array holding " + detail::describe(&e));
    v.push_back(e.value<double>().value());
  }
  return v;
}

}  // namespace

std::vector<FactResidual> evaluate_facts(const Robot& robot, const std::vector<CalibrationFact>& facts) {
  std::vector<FactResidual> out;
  for (const auto& f : facts) {
    FactResidual r;
    Evaluator::residual(robot, f, nullptr, r);
    out.push_back(std::move(r));
  }
  return out;
}

CalibrationProblem load_calibration_problem(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DescriptionFileError(path + ": cannot open the facts file");
  std::ostringstream ss;
  ss << in.rdbuf();
  toml::table root = detail::parse_toml(ss.str(), path);
  Fields top(root, path, "");
  CalibrationProblem pb;
  pb.facts_source = path;
  std::filesystem::path desc = top.string("description");
  if (desc.is_relative()) desc = std::filesystem::path(path).parent_path() / desc;
  pb.description_source = desc.lexically_normal().string();
  {
    std::ifstream d(pb.description_source, std::ios::binary);
    if (!d) top.fail("description", "a readable robot description", "\"" + pb.description_source + "\"");
    std::ostringstream ds;
    ds << d.rdbuf();
    pb.description_text = ds.str();
  }
  pb.algorithm = top.string_or("algorithm", "LD_SLSQP");
  if (pb.algorithm != "LD_SLSQP" && pb.algorithm != "LN_BOBYQA")
    top.fail("algorithm", "\"LD_SLSQP\" or \"LN_BOBYQA\"", "\"" + pb.algorithm + "\"");
  pb.max_evaluations = static_cast<int>(top.number_or("max_evaluations", pb.max_evaluations));
  // The robot, for the units of the facts' vectors.
  std::unique_ptr<Robot> robot = parse_robot(pb.description_text, pb.description_source);

  const toml::array& params = top.array("parameters");
  for (std::size_t i = 0; i < params.size(); ++i) {
    std::string k = "parameters[" + std::to_string(i + 1) + "]";
    if (!params.get(i)->is_table()) top.fail(k, "a table", detail::describe(params.get(i)));
    Fields f(*params.get(i)->as_table(), path, k);
    CalibrationParameter p;
    p.key = f.string("key");
    p.min = f.number("min");
    p.max = f.number("max");
    if (!(p.min < p.max)) f.fail("max", "a value above min", detail::describe(f.raw().get("max")));
    if (f.has("start")) {
      p.start = f.number("start");
      if (*p.start < p.min || *p.start > p.max) f.fail("start", "a value within [min, max]", detail::describe(f.raw().get("start")));
    }
    pb.parameters.push_back(p);
  }
  const toml::array& facts = top.array("facts");
  for (std::size_t i = 0; i < facts.size(); ++i) {
    std::string k = "facts[" + std::to_string(i + 1) + "]";
    if (!facts.get(i)->is_table()) top.fail(k, "a table", detail::describe(facts.get(i)));
    Fields f(*facts.get(i)->as_table(), path, k);
    CalibrationFact fact;
    fact.name = f.string_or("name", k);
    auto vec_in = [&](const char* key, bool actuator) {
      std::vector<double> v = read_numbers(f, key);
      int n = actuator ? robot->num_actuators() : robot->num_joints();
      if (static_cast<int>(v.size()) != n) f.fail(key, std::to_string(n) + " values", std::to_string(v.size()));
      Vec out(n);
      for (int j = 0; j < n; ++j)
        out[j] = to_internal(actuator ? robot->info().actuators[j].unit : robot->info().joints[j].unit, v[j]);
      return out;
    };
    if (f.has("actuator") == f.has("joint")) f.fail("actuator", "exactly one of actuator or joint (the input)", "both or neither");
    fact.input = f.has("actuator") ? Position::actuator(vec_in("actuator", true)) : Position::joint(vec_in("joint", false));
    int outputs = f.has("trans") + f.has("expect_actuator") + f.has("expect_joint");
    if (outputs != 1) f.fail("trans", "exactly one of trans, expect_actuator or expect_joint", std::to_string(outputs));
    std::size_t ncomp;
    if (f.has("trans")) {
      Fields t(f.table("trans"), path, f.path("trans"));
      Eigen::Vector3d r = t.vec3("rxyz"), v = t.vec3("vect");
      fact.output = Space::Cartesian;
      fact.expected_pose.linear() = rxyz(deg2rad(r[0]), deg2rad(r[1]), deg2rad(r[2]));
      fact.expected_pose.translation() = v;
      ncomp = 6;
    } else if (f.has("expect_actuator")) {
      fact.output = Space::Actuator;
      fact.expected = vec_in("expect_actuator", true);
      ncomp = robot->num_actuators();
    } else {
      fact.output = Space::Joint;
      fact.expected = vec_in("expect_joint", false);
      ncomp = robot->num_joints();
    }
    if (fact.input.space == Space::Joint && fact.output == Space::Joint) f.fail("expect_joint", "another space than the input", "joint to joint");
    if (f.has("weights")) {
      fact.weights = read_numbers(f, "weights");
      if (fact.weights.size() != ncomp) f.fail("weights", std::to_string(ncomp) + " weights", std::to_string(fact.weights.size()));
      for (double w : fact.weights)
        if (!(w >= 0)) f.fail("weights", "weights >= 0", "a negative weight");
    } else {
      fact.weights.assign(ncomp, 1.0);
    }
    pb.facts.push_back(std::move(fact));
  }
  if (pb.parameters.empty()) top.fail("parameters", "at least one [[parameters]]", "none");
  if (pb.facts.empty()) top.fail("facts", "at least one [[facts]]", "none");
  return pb;
}

CalibrationResult calibrate(const CalibrationProblem& pb) {
  Evaluator ev(pb);
  const std::size_t n = pb.parameters.size();
  std::vector<double> x(n), lo(n), hi(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& p = pb.parameters[i];
    lo[i] = p.min;
    hi[i] = p.max;
    x[i] = p.start ? *p.start : find_node(ev.base, p.key)->value<double>().value();
    x[i] = std::clamp(x[i], lo[i], hi[i]);
  }
  CalibrationResult res;
  res.start = x;
  res.cost_start = ev.cost(x);

  nlopt::algorithm alg = pb.algorithm == "LN_BOBYQA" ? nlopt::LN_BOBYQA : nlopt::LD_SLSQP;
  nlopt::opt opt(alg, static_cast<unsigned>(n));
  opt.set_lower_bounds(lo);
  opt.set_upper_bounds(hi);
  opt.set_ftol_abs(pb.ftol_abs);
  opt.set_xtol_rel(pb.xtol_rel);
  opt.set_maxeval(pb.max_evaluations);
  struct Ctx {
    Evaluator* ev;
    const std::vector<double>* lo;
    const std::vector<double>* hi;
  } ctx{&ev, &lo, &hi};
  opt.set_min_objective(
      [](const std::vector<double>& xv, std::vector<double>& grad, void* data) -> double {
        auto* c = static_cast<Ctx*>(data);
        double f0 = c->ev->cost(xv);
        if (!grad.empty()) {
          std::vector<double> xp = xv;
          for (std::size_t i = 0; i < xv.size(); ++i) {
            double h = 1e-7 * std::max(1.0, std::abs(xv[i]));
            double a = std::max((*c->lo)[i], xv[i] - h), b = std::min((*c->hi)[i], xv[i] + h);
            xp[i] = b;
            double fb = c->ev->cost(xp);
            xp[i] = a;
            double fa = c->ev->cost(xp);
            xp[i] = xv[i];
            grad[i] = (fb - fa) / (b - a);
          }
        }
        return f0;
      },
      &ctx);
  double fmin = res.cost_start;
  try {
    nlopt::result r = opt.optimize(x, fmin);
    res.ok = r > 0;
    const char* names[] = {"", "success", "stopval reached", "ftol reached", "xtol reached", "maxeval reached", "maxtime reached"};
    res.message = (r >= 1 && r <= 6) ? names[r] : "nlopt result " + std::to_string(static_cast<int>(r));
  } catch (const std::exception& e) {
    // SLSQP may stop on a roundoff-limited step at the optimum; keep the best point.
    res.ok = fmin < res.cost_start || fmin < 1e-12;
    res.message = e.what();
  }
  res.values = x;
  res.cost = ev.cost(x);
  res.evaluations = ev.evaluations;
  std::unique_ptr<Robot> fitted = ev.robot(x);
  res.residuals = evaluate_facts(*fitted, pb.facts);

  // Write the values back into the text, last position first.
  toml::table orig = detail::parse_toml(pb.description_text, pb.description_source);
  std::vector<std::size_t> line_start{0};
  for (std::size_t i = 0; i < pb.description_text.size(); ++i)
    if (pb.description_text[i] == '\n') line_start.push_back(i + 1);
  struct Edit {
    std::size_t begin, end;
    std::string text;
  };
  std::vector<Edit> edits;
  for (std::size_t i = 0; i < n; ++i) {
    toml::node* node = find_node(orig, pb.parameters[i].key);
    const auto& src = node->source();
    std::size_t b = line_start[src.begin.line - 1] + src.begin.column - 1, e = b;
    while (e < pb.description_text.size() && std::string_view("+-0123456789.eE_").find(pb.description_text[e]) != std::string_view::npos) ++e;
    edits.push_back({b, e, format_number(x[i])});
  }
  std::sort(edits.begin(), edits.end(), [](const Edit& a, const Edit& b) { return a.begin > b.begin; });
  res.description = pb.description_text;
  for (const auto& e : edits) res.description.replace(e.begin, e.end - e.begin, e.text);
  return res;
}

}  // namespace ups::kin
