// Fuzz target `robot`: the robot description loader (kin::parse_robot) on arbitrary bytes.
//
// Must hold: parse_robot returns a robot or throws kin::DescriptionError (never another
// exception, never a crash). A robot it returns is usable: its home is finite and within the
// actuators' travel (the loader checks it); the direct map at home, and the forward and
// inverse maps after it, give finite values whenever they report success; and a point-to-point
// motion from home to the middle of every actuator's travel is either refused with a
// plan::PlanError or planned within limits (check_timeline).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace ups;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::unique_ptr<kin::Robot> robot;
  try {
    robot = kin::parse_robot(text, "fuzz.toml");
  } catch (const kin::DescriptionError&) {
    return 0;
  }
  FUZZ_CHECK(robot != nullptr, "parse_robot returned null without an error");
  const kin::Vec home = robot->home();
  FUZZ_CHECK(fuzz::finite(home) && robot->actuator_out_of_limits(home) < 0, "home " + fuzz::vec_text(home));
  kin::Vec phi;
  if (robot->direct(home, phi)) {
    FUZZ_CHECK(fuzz::finite(phi), "direct(home) = " + fuzz::vec_text(phi));
    const kin::Pose T = robot->forward(phi);
    FUZZ_CHECK(T.matrix().allFinite(), "forward(direct(home)) is not finite");
    kin::InverseOptions opt;
    opt.seed = &phi;
    kin::Vec phi2;
    if (robot->inverse(T, opt, phi2)) FUZZ_CHECK(fuzz::finite(phi2), "inverse(forward(direct(home))) = " + fuzz::vec_text(phi2));
  }
  kin::Vec mid = home;
  for (int i = 0; i < robot->num_actuators(); ++i) {
    const auto& a = robot->info().actuators[static_cast<std::size_t>(i)];
    mid[i] = 0.5 * (a.min + a.max);
  }
  plan::Planner planner(*robot, home);
  plan::MotionCommand cmd;
  cmd.points.push_back(kin::Position::actuator(mid));
  cmd.modal = plan::Modal::defaults(robot->info());
  try {
    planner.append(cmd);
  } catch (const plan::PlanError&) {
    return 0;
  }
  fuzz::check_timeline(planner);
  return 0;
}
