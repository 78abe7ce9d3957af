// Robot description: the run-time settings every robot has (lookahead, safety inputs, the
// following-error limit per actuator), their defaults and their errors.
#include <gtest/gtest.h>

#include "common.hpp"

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
