// The servo-board protocol over loopback UDP: the same run through NetDriver and an emulated
// ServoBoard as through the ServoEmulator directly; a board that does not answer is an error.
#include <gtest/gtest.h>

#include <thread>

#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

struct Outcome {
  std::vector<rt::SegmentReport> report;
  std::vector<kin::Vec> measured;
};

Outcome run(const kin::Robot& robot, rt::Driver& d, const std::vector<rt::AxisDynamics>& model) {
  rt::Controller::Options opt;
  opt.dynamics = model;
  rt::Controller ctl(robot, d, opt);
  Outcome o;
  ctl.on_tick([&](const rt::Command&, const kin::Vec& m) { o.measured.push_back(m); });
  for (const auto& c : test::listing1_commands(robot.info(), {true})) ctl.submit(c);
  ctl.set_output(3, true, {});
  ctl.dwell(0.1);
  ctl.sync();
  o.report = ctl.report();
  return o;
}

}  // namespace

TEST(NetDriver, ListingOneThroughTheBoardMatchesTheEmulator) {
  auto robot = kin::default_robot();
  rt::ServoBoard board(robot->info());
  board.servo().io().set_loopback(true);
  std::thread server([&] { board.serve(); });
  rt::ServoEmulator local(robot->info());
  local.io().set_loopback(true);
  Outcome direct = run(*robot, local, local.model());
  Outcome over_net;
  {
    rt::NetDriver net(robot->info(), local.model(), "127.0.0.1", board.port());
    over_net = run(*robot, net, local.model());
    EXPECT_TRUE(net.input(3));   // output 3 went to the board and came back on its input
  }
  board.stop();
  server.join();
  ASSERT_EQ(over_net.report.size(), 2u);
  EXPECT_EQ(over_net.report[1].end_tick, 245);
  ASSERT_EQ(over_net.measured.size(), direct.measured.size());
  EXPECT_EQ(board.requests(), static_cast<long>(direct.measured.size()) + 1);   // + the start
  // Feedforward crosses the wire as 16-bit DAC counts: a few encoder counts at most.
  const double count = 1.0 / 2000;
  for (std::size_t k = 0; k < direct.measured.size(); ++k)
    ASSERT_LE((over_net.measured[k] - direct.measured[k]).cwiseAbs().maxCoeff(), 3 * count + 1e-9) << "tick " << k;
}

TEST(NetDriver, ABoardThatDoesNotAnswerIsAnError) {
  auto robot = kin::default_robot();
  int port;
  {
    rt::ServoBoard probe(robot->info());   // a port nobody will listen on after this
    port = probe.port();
  }
  rt::NetDriver net(robot->info(), rt::default_dynamics(robot->info()), "127.0.0.1", port, 20);
  try {
    net.start(robot->home());
    FAIL() << "expected a RuntimeFault";
  } catch (const rt::RuntimeFault& e) {
    EXPECT_NE(std::string(e.what()).find("no answer from the board at 127.0.0.1:" + std::to_string(port)),
              std::string::npos)
        << e.what();
  }
}

TEST(NetDriver, ABadAddressIsAnError) {
  auto robot = kin::default_robot();
  EXPECT_THROW(rt::NetDriver(robot->info(), {}, "not-an-address", 5000), rt::RuntimeFault);
  EXPECT_THROW(rt::NetDriver(robot->info(), {}, "127.0.0.1", 70000), rt::RuntimeFault);
}
