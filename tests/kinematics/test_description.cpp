// Robot description: the run-time settings every robot has (lookahead, safety inputs, the
// following-error limit per actuator), the numeric inverse's settings, their defaults and
// their errors.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "common.hpp"
#include "dh_robot.hpp"

using namespace ups::kin;

namespace {
std::unique_ptr<Robot> with(const std::string& extra_top, const std::string& actuator_extra = "") {
  std::string t(default_robot_toml());
  if (!actuator_extra.empty()) {
    const auto p = t.find("counts_per_unit");
    EXPECT_NE(p, std::string::npos);
    t.insert(p, actuator_extra + "\n");
  }
  return parse_robot(t + "\n" + extra_top, "x.toml");   // new tables go after the last one
}
std::string error_of(const std::string& extra_top, const std::string& actuator_extra = "") {
  try {
    with(extra_top, actuator_extra);
  } catch (const DescriptionError& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST(Description, RunTimeSettingsHaveDefaults) {
  auto r = default_robot();
  EXPECT_EQ(r->info().lookahead.segments, 4);
  EXPECT_EQ(r->info().lookahead.seconds, 10.0);
  EXPECT_EQ(r->info().safety.estop_input, 0);
  for (const auto& a : r->info().actuators) {
    // 1000 encoder counts, in internal units.
    const double per_internal = a.unit == Unit::Degree ? a.counts_per_unit * 180 / kPi : a.counts_per_unit;
    EXPECT_NEAR(a.following_error * per_internal, 1000.0, 1e-9) << a.name;
  }
}

TEST(Description, RunTimeSettingsAreRead) {
  auto r = with("[lookahead]\nsegments = 8\nseconds = 2.5\n[safety]\nestop_input = 12\nestop_active = \"off\"\n",
                "following_error = 0.25");
  EXPECT_EQ(r->info().lookahead.segments, 8);
  EXPECT_EQ(r->info().lookahead.seconds, 2.5);
  EXPECT_EQ(r->info().safety.estop_input, 12);
  EXPECT_FALSE(r->info().safety.estop_active);
  EXPECT_EQ(r->info().actuators[0].following_error, 0.25);   // q1 is in inches
}

TEST(Description, RunTimeSettingsAreChecked) {
  EXPECT_NE(error_of("[lookahead]\nsegments = 0\n").find("x.toml: lookahead.segments: expected a whole number from 1 to 64"),
            std::string::npos);
  EXPECT_NE(error_of("[lookahead]\nseconds = -1\n").find("lookahead.seconds: expected a number of seconds in (0, 3600]"),
            std::string::npos);
  EXPECT_NE(error_of("[lookahead]\nahead = 3\n").find("lookahead"), std::string::npos);
  EXPECT_NE(error_of("[safety]\nestop_input = 1.5\n").find("safety.estop_input: expected an input number"),
            std::string::npos);
  EXPECT_NE(error_of("[safety]\nestop_active = \"maybe\"\n").find("safety.estop_active: expected \"on\" or \"off\""),
            std::string::npos);
  EXPECT_NE(error_of("", "following_error = 0").find("actuators[1].following_error: expected a positive number"),
            std::string::npos);
}

namespace {
// The PUMA's description with its [kinematics.ik] table's body replaced.
std::string puma_with_ik(const std::string& body) {
  std::ifstream f(kt::robot_path("puma560.toml"));
  std::stringstream s;
  s << f.rdbuf();
  std::string t = s.str();
  const auto a = t.find("[kinematics.ik]\n");
  const auto b = t.find("[[kinematics.links]]", a);
  EXPECT_NE(a, std::string::npos);
  EXPECT_NE(b, std::string::npos);
  return t.replace(a, b - a, "[kinematics.ik]\n" + body + "\n");
}
std::string ik_error(const std::string& body) {
  try {
    parse_robot(puma_with_ik(body), "p.toml");
  } catch (const DescriptionError& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST(Description, InverseSettingsAreRead) {
  auto r = parse_robot(puma_with_ik("solver = \"newton\"\nmax_iterations = 300\nmax_evaluations = 50\nrandom_seed = 3\n"
                                    "position_tolerance = 1e-9\norientation_tolerance_deg = 1e-7"),
                       "p.toml");
  const auto& s = dynamic_cast<const detail::DhRobot&>(*r).ik().settings();
  EXPECT_EQ(s.mode, detail::IkMode::Newton);
  EXPECT_EQ(s.max_iterations, 300);
  EXPECT_EQ(s.max_evaluations, 50);
  EXPECT_EQ(s.seed, 3u);
  EXPECT_EQ(s.position_tolerance, 1e-9);
  EXPECT_NEAR(s.orientation_tolerance, deg2rad(1e-7), 1e-22);
  auto d = parse_robot(puma_with_ik(""), "p.toml");
  const auto& ds = dynamic_cast<const detail::DhRobot&>(*d).ik().settings();
  EXPECT_EQ(ds.mode, detail::IkMode::NewtonSlsqp);
  EXPECT_EQ(ds.max_iterations, 2000);
  EXPECT_EQ(ds.max_evaluations, 1000);
}

// A misspelt or obsolete setting of the inverse is an error that names it, never ignored:
// the wall-clock deadline and the race are gone, and the error says what replaced them.
TEST(Description, InverseSettingsAreChecked) {
  EXPECT_NE(ik_error("timeout_ms = 5.0").find("p.toml: kinematics.ik.timeout_ms: no longer exists: the numeric inverse "
                                              "is bounded by max_iterations"),
            std::string::npos)
      << ik_error("timeout_ms = 5.0");
  EXPECT_NE(ik_error("solver = \"race\"").find("p.toml: kinematics.ik.solver: \"race\" no longer exists"),
            std::string::npos);
  EXPECT_NE(ik_error("solver = \"race\"").find("use \"newton-slsqp\""), std::string::npos);
  EXPECT_NE(ik_error("solver = \"fast\"").find("kinematics.ik.solver: expected \"newton-slsqp\", \"newton\" or \"slsqp\""),
            std::string::npos);
  EXPECT_NE(ik_error("max_iteration = 100").find("kinematics.ik.max_iteration: unknown key (expected one of solver, "
                                                 "max_iterations, max_evaluations"),
            std::string::npos);
  EXPECT_NE(ik_error("max_iterations = 0").find("kinematics.ik.max_iterations: expected a whole number from 1"),
            std::string::npos);
  EXPECT_NE(ik_error("max_evaluations = 2.5").find("kinematics.ik.max_evaluations: expected a whole number from 1"),
            std::string::npos);
  EXPECT_NE(ik_error("random_seed = -1").find("kinematics.ik.random_seed: expected a whole number from 0"),
            std::string::npos);
  EXPECT_NE(ik_error("position_tolerance = 0").find("kinematics.ik.position_tolerance: expected a positive number"),
            std::string::npos);
  EXPECT_NE(ik_error("solver = 3").find("kinematics.ik.solver: expected a string"), std::string::npos);
}

// The other kinematics tables refuse unknown keys too.
TEST(Description, KinematicsTablesRefuseUnknownKeys) {
  std::string t = puma_with_ik("");
  std::string link = t;
  link.insert(link.find("alpha = 0.0"), "alfa = 90.0\n");
  try {
    parse_robot(link, "p.toml");
    ADD_FAILURE() << "no error";
  } catch (const DescriptionError& e) {
    EXPECT_NE(std::string(e.what()).find("p.toml: kinematics.links[1].alfa: unknown key"), std::string::npos) << e.what();
  }
  std::string ups(default_robot_toml());
  ups.insert(ups.find("r1 = ["), "lut_nodes = 3\n");
  try {
    parse_robot(ups, "u.toml");
    ADD_FAILURE() << "no error";
  } catch (const DescriptionError& e) {
    EXPECT_NE(std::string(e.what()).find("u.toml: kinematics.wrist.lut_nodes: unknown key"), std::string::npos) << e.what();
  }
}

namespace {
// The default robot's description with `from` replaced by `to` (once).
std::string replaced_error(const std::string& from, const std::string& to) {
  std::string t(default_robot_toml());
  const auto p = t.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  if (p != std::string::npos) t.replace(p, from.size(), to);
  try {
    parse_robot(t, "x.toml");
  } catch (const DescriptionError& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

// Every number of a description is finite and in a range the layers below can use; the
// message names the key at fault.
TEST(Description, PosesAreFiniteAndBounded) {
  const std::string tool = "vect = [-27.867421, 3.023347, 0.0]";
  EXPECT_NE(replaced_error(tool, "vect = [0, inf, 2]").find("x.toml: tool.vect: expected an array of 3 finite numbers"),
            std::string::npos)
      << replaced_error(tool, "vect = [0, inf, 2]");
  EXPECT_NE(replaced_error(tool, "vect = [nan, 0, 2]").find("tool.vect: expected an array of 3 finite numbers"),
            std::string::npos);
  EXPECT_NE(replaced_error(tool, "vect = [0, 1e9, 2]").find("tool.vect: expected offsets from -10000 to 10000 in"),
            std::string::npos);
  EXPECT_NE(replaced_error("rxyz = [0.0, 0.0, 0.0]\nvect = [-27", "rxyz = [0.0, 720.5, 0.0]\nvect = [-27")
                .find("tool.rxyz: expected angles from -360 to 360 degrees"),
            std::string::npos);
  // A NaN in the workspace's min is blamed on min, not on max.
  EXPECT_NE(replaced_error("min = [-20.0, -51.0, -24.0]", "min = [-20.0, nan, -24.0]")
                .find("x.toml: workspace.min: expected an array of 3 finite numbers"),
            std::string::npos)
      << replaced_error("min = [-20.0, -51.0, -24.0]", "min = [-20.0, nan, -24.0]");
}

TEST(Description, EncoderCountsCarryTheAxis) {
  // q1: travel [-5, 90] in. 1e300 counts per inch overflow the protocol's 32-bit counts;
  // 1e-300 leave no following-error check (1000 counts would be beyond the travel).
  const std::string cpu = "counts_per_unit = 2000";
  EXPECT_NE(replaced_error(cpu, "counts_per_unit = 1e300").find("x.toml: actuators[1].counts_per_unit: expected a count per "
                                                                "in that puts the travel and its following error within "
                                                                "the protocol's 32-bit counts"),
            std::string::npos)
      << replaced_error(cpu, "counts_per_unit = 1e300");
  EXPECT_NE(replaced_error(cpu, "counts_per_unit = 1e-300")
                .find("actuators[1].counts_per_unit: expected a count per unit that makes the default following error "
                      "(1000 counts) at most the travel"),
            std::string::npos)
      << replaced_error(cpu, "counts_per_unit = 1e-300");
  // 90 in and 0.1 in of following error: 22,600,000 counts per inch are 2,036,260,000 counts, within
  // 2^31 - 2^16 = 2,147,418,112; 24,000,000 are 2,162,400,000, beyond.
  EXPECT_EQ(replaced_error(cpu, "counts_per_unit = 22600000\nfollowing_error = 0.1"), "no error");
  EXPECT_NE(replaced_error(cpu, "counts_per_unit = 24000000\nfollowing_error = 0.1").find("actuators[1].counts_per_unit"),
            std::string::npos);
  // A following error below one count is named as such.
  EXPECT_NE(replaced_error(cpu, "counts_per_unit = 2000\nfollowing_error = 0.0001")
                .find("actuators[1].following_error: expected a following error of at least one encoder count"),
            std::string::npos);
}
