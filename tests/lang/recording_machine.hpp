// A Machine for the language's unit tests: records every call in order (and can be told to
// throw PlanError on the n-th motion, as the planner would).
#pragma once

#include <string>
#include <vector>

#include "internal.hpp"
#include "test_robot.hpp"
#include "ups/lang.hpp"

namespace ups::lang::test {

/// Records every Machine call; can be told to throw PlanError on the n-th motion.
class RecordingMachine : public Machine {
 public:
  std::vector<plan::MotionCommand> motions;
  std::vector<std::string> calls;
  int fail_motion = -1;
  kin::Vec q = TestRobot().home();
  void motion(const plan::MotionCommand& c) override {
    if (static_cast<int>(motions.size()) == fail_motion) throw plan::PlanError(c.loc, "beyond a limit (planner)");
    motions.push_back(c);
    calls.push_back("motion");
  }
  void sync(const SourceLoc&) override { calls.push_back("sync"); }
  void dwell(double s, const SourceLoc&) override { calls.push_back("dwell " + format_number(s)); }
  void set_output(int n, bool on, const SourceLoc&) override {
    calls.push_back("out " + std::to_string(n) + (on ? " on" : " off"));
  }
  void wait_input(int n, bool on, const SourceLoc&) override {
    calls.push_back("in " + std::to_string(n) + (on ? " on" : " off"));
  }
  kin::Vec here(const SourceLoc&) override {
    calls.push_back("here");
    return q;
  }
  kin::Vec commanded(const SourceLoc&) override { return q; }
  bool input(int n, const SourceLoc&) override {
    calls.push_back("input " + std::to_string(n));
    return false;
  }
  bool output(int n, const SourceLoc&) override {
    calls.push_back("output " + std::to_string(n));
    return true;
  }
  /// Comes when `came` says so (default: always).
  bool came = true;
  bool wait_input_for(int n, bool on, double t, const SourceLoc&) override {
    calls.push_back("in " + std::to_string(n) + (on ? " on" : " off") + " timeout " + format_number(t));
    return came;
  }
};

}  // namespace ups::lang::test
