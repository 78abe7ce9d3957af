// The carriage through the board (protocol version 4): a program that moves the arm, moves
// the carriage with the arm at rest and moves the arm again, sent through NetDriver to a
// ServoBoard built from the robot, is the same servo cycles, to the bit, as the same set points
// on an in-process ServoEmulator — the arm's counts and the carriage's in every answer, the
// carriage's largest following error — and the board refuses none of its set points.
//
// The board runs at time scale 64 (0.5 ms periods), its watchdog long: the test clocks the
// driver itself, as fast as the board answers and never faster than its period. No assertion
// is about time.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <optional>

#include "listing2.hpp"
#include "../drivers/net_helpers.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

constexpr double kScale = 64;

/// Listing 2's first motion (`move E`), `carriage 4` at the carriage's own limits (2 in/s,
/// 2 in/s²), and back home in actuator space.
std::vector<plan::MotionCommand> carriage_program(const kin::Robot& robot) {
  std::vector<plan::MotionCommand> out;
  out.push_back(test::listing2_commands(robot.info())[0]);
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Carriage;
  c.carriage = 4;
  c.modal = plan::Modal::defaults(robot.info());
  c.modal.speed = c.modal.acceleration = c.modal.deceleration = 1;   // 2 in/s, 2 in/s²: 3 s
  out.push_back(c);
  plan::MotionCommand home;
  home.modal = plan::Modal::defaults(robot.info());
  home.points = {kin::Position::actuator(robot.home())};
  out.push_back(home);
  return out;
}


}  // namespace

TEST(ServoBoard, ACarriageProgramThroughTheBoardIsTheInProcessEmulatorsRun) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  ASSERT_TRUE(info.carriage);
  // The controller's set points, from a run on the in-process emulator.
  std::vector<rt::Command> commands;
  {
    rt::ServoEmulator servo(*robot);
    rt::Controller::Options opt;
    opt.feedforward = std::make_shared<const rt::Feedforward>(*robot, rt::FeedforwardMode::Full);
    rt::Controller ctl(*robot, servo, opt);
    ctl.on_tick([&](const rt::Command& c, const kin::Vec&) { commands.push_back(c); });
    for (const auto& c : carriage_program(*robot)) ctl.submit(c);
    ctl.sync();
  }
  ASSERT_GT(commands.size(), 100u);
  bool carriage_moved = false;
  for (const auto& c : commands) carriage_moved = carriage_moved || c.carriage_v > 0;
  ASSERT_TRUE(carriage_moved);
  EXPECT_EQ(commands.back().carriage, 4.0);

  // The same set points on an in-process emulator seated where the board seats its servos.
  rt::ServoEmulator local(*robot);
  local.start_carriage(info.carriage->home);
  local.start(test::seated(info, robot->home()));
  const int samples = static_cast<int>(std::lround(info.timing.tick_ms / info.timing.servo_ms));
  std::vector<kin::Vec> local_measured;
  std::vector<double> local_carriage;
  for (const auto& c : commands) {
    local.send(c);
    for (int k = 0; k < samples; ++k) local.clock(info.timing.servo_ms / 1000.0);
    local_measured.push_back(local.measured());
    local_carriage.push_back(local.measured_carriage());
  }
  ASSERT_FALSE(local.fault());
  EXPECT_NEAR(local_carriage.back(), 4.0, 3 / info.carriage->counts_per_unit);

  for (int attempt = 1;; ++attempt) {
    rt::ServoBoard::Options bopt;
    bopt.time_scale = kScale;
    bopt.watchdog_periods = 100000;   // the test is not about the watchdog
    test::Served board(*robot, bopt);
    std::vector<kin::Vec> measured;
    std::vector<double> carriage;
    std::optional<rt::DriverFault> fault;
    {
      rt::NetDriver net(info, rt::default_dynamics(*robot), "127.0.0.1", board.board.port(), 200, kScale);
      ASSERT_TRUE(net.carries_carriage());
      net.start_carriage(info.carriage->home);
      net.start(robot->home());
      test::on_clock_thread([&] {
        auto next = std::chrono::steady_clock::now();
        for (const auto& c : commands) {
          test::answered_cycle(net, c, info, kScale, next);
          if (net.fault()) break;
          measured.push_back(net.measured());
          carriage.push_back(net.measured_carriage());
        }
      });
      fault = net.fault();
    }
    board.join();
    if (fault && test::lost_link(*fault) && attempt < test::kLinkAttempts) continue;   // the machine's load, not the board
    ASSERT_FALSE(fault) << fault->what();
    const auto st = board.board.stats();
    EXPECT_EQ(st.set_points_refused, 0);   // the carriage's checks pass every set point, the arm at rest with it
    EXPECT_EQ(st.executed, static_cast<long>(commands.size()) + 1);
    EXPECT_EQ(st.own_cycles, 0);
    const rt::ServoStats b = board.board.servo().stats(), l = local.stats();
    ASSERT_EQ(b.samples, l.samples);
    EXPECT_EQ(b.carriage_max_error, l.carriage_max_error);
    for (int i = 0; i < robot->num_actuators(); ++i)
      EXPECT_EQ(b.sum_sq_error[i], l.sum_sq_error[i]) << info.actuators[static_cast<std::size_t>(i)].name;
    ASSERT_EQ(measured.size(), local_measured.size());
    for (std::size_t k = 0; k < measured.size(); ++k) {
      ASSERT_EQ(measured[k], local_measured[k]) << "tick " << k;
      ASSERT_EQ(carriage[k], local_carriage[k]) << "tick " << k;
    }
    break;
  }
}
