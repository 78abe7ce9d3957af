// The emulated board runs the in-process emulator's rigid-body plant: Listing 2's set points
// through NetDriver and a ServoBoard built from the robot (a 70 lb package the controller is
// not told of) are the same servo cycles, to the bit, as the same set points on an in-process
// ServoEmulator; and every feedforward the trajectory task sends on Listing 2 — each mode, the
// arm empty and a 70 lb package declared — is within the board's bound (FeedforwardBound).
//
// The board runs at time scale 64 (0.5 ms periods) for the length of one Listing 2 (about
// 0.6 s of wall time), its watchdog long: the test clocks the driver itself, as fast as the
// board answers and never faster than its period. No assertion is about time.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <thread>

#include "listing2.hpp"
#include "../drivers/net_helpers.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

constexpr double kPackage = 70;   // lb, at the TCP, undeclared
constexpr double kScale = 64;

struct EmulatedRun {
  std::vector<rt::Command> commands;   // every set point the controller sent
  rt::ServoStats stats;                // of the in-process emulator it sent them to
};

/// Listing 2 in virtual time on the in-process emulator (rigid-body plant carrying `package`),
/// with the trajectory task's feedforward of `mode` and `declared` lb declared.
EmulatedRun listing2_on_emulator(const kin::Robot& robot, rt::FeedforwardMode mode, double package, double declared) {
  rt::ServoOptions so;
  so.package_lb = package;
  rt::ServoEmulator servo(robot, so);
  rt::Controller::Options opt;
  opt.feedforward = std::make_shared<const rt::Feedforward>(robot, mode);
  EmulatedRun run;
  {
    rt::Controller ctl(robot, servo, opt);
    ctl.on_tick([&](const rt::Command& c, const kin::Vec&) { run.commands.push_back(c); });
    for (const auto& c : test::listing2_commands(robot.info(), declared)) ctl.submit(c);
    ctl.sync();
  }
  run.stats = servo.stats();
  return run;
}


double worst(const kin::Vec& v) { return v.maxCoeff(); }

}  // namespace

TEST(ServoBoard, ListingTwoThroughTheBoardIsTheInProcessEmulatorsRigidBodyRun) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  ASSERT_TRUE(info.dynamics);
  const EmulatedRun emulated = listing2_on_emulator(*robot, rt::FeedforwardMode::Full, kPackage, 0);
  ASSERT_GT(emulated.commands.size(), 1100u);

  // The same set points on an in-process emulator seated where the board seats its servos
  // (the start's counts), cycle by cycle: what the board's servos must do, to the bit.
  rt::ServoOptions so;
  so.package_lb = kPackage;
  rt::ServoEmulator local(*robot, so);
  local.start(test::seated(info, robot->home()));
  const int samples = static_cast<int>(std::lround(info.timing.tick_ms / info.timing.servo_ms));
  std::vector<kin::Vec> local_measured;
  for (const auto& c : emulated.commands) {
    local.send(c);
    for (int k = 0; k < samples; ++k) local.clock(info.timing.servo_ms / 1000.0);
    local_measured.push_back(local.measured());
  }
  ASSERT_FALSE(local.fault());

  // Through the wire: NetDriver → UDP → ServoBoard(robot) → the same ServoEmulator code.
  for (int attempt = 1;; ++attempt) {
    rt::ServoBoard::Options bopt;
    bopt.time_scale = kScale;
    bopt.watchdog_periods = 100000;   // the test is not about the watchdog
    bopt.package_lb = kPackage;
    test::Served board(*robot, bopt);
    std::vector<kin::Vec> measured;
    std::optional<rt::DriverFault> fault;
    {
      rt::NetDriver net(info, rt::default_dynamics(*robot), "127.0.0.1", board.board.port(), 200, kScale);
      net.start(robot->home());
      measured.reserve(emulated.commands.size());
      test::on_clock_thread([&] {
        auto next = std::chrono::steady_clock::now();
        for (const auto& c : emulated.commands) {
          test::answered_cycle(net, c, info, kScale, next);
          if (net.fault()) break;
          measured.push_back(net.measured());
        }
      });
      fault = net.fault();
    }
    board.join();
    if (fault && test::lost_link(*fault) && attempt < test::kLinkAttempts) continue;   // the machine's load, not the board
    ASSERT_FALSE(fault) << fault->what();
    const auto st = board.board.stats();
    EXPECT_EQ(st.set_points_refused, 0);   // the board's checks pass every set point of the run
    EXPECT_EQ(st.executed, static_cast<long>(emulated.commands.size()) + 1);   // + the start
    EXPECT_EQ(st.own_cycles, 0);

    // The same servo cycles: every sample's error, the largest and the RMS, bit for bit, and
    // every answer the encoder counts of the in-process emulator at that cycle's end.
    const rt::ServoStats b = board.board.servo().stats(), l = local.stats();
    ASSERT_EQ(b.samples, l.samples);
    for (int i = 0; i < robot->num_actuators(); ++i) {
      EXPECT_EQ(b.max_error_counts[i], l.max_error_counts[i]) << info.actuators[static_cast<std::size_t>(i)].name;
      EXPECT_EQ(b.sum_sq_error[i], l.sum_sq_error[i]) << info.actuators[static_cast<std::size_t>(i)].name;
      EXPECT_EQ(b.saturated[i], l.saturated[i]) << info.actuators[static_cast<std::size_t>(i)].name;
    }
    ASSERT_EQ(measured.size(), local_measured.size());
    for (std::size_t k = 0; k < measured.size(); ++k) ASSERT_EQ(measured[k], local_measured[k]) << "tick " << k;

    // And the controller's own run on the in-process emulator (seated at the exact home, not
    // its counts): the same following error to within a count of the seat's quantisation.
    for (int i = 0; i < robot->num_actuators(); ++i)
      EXPECT_NEAR(b.max_error_counts[i], emulated.stats.max_error_counts[i], 1.0)
          << info.actuators[static_cast<std::size_t>(i)].name;
    // The package shows: the rigid-body plant, not the decoupled fallback (whose largest
    // error on these set points is another number altogether).
    EXPECT_GT(worst(b.max_error_counts), 5.0);
    std::printf("Listing 2, full feedforward, %.0f lb undeclared: largest following error %.0f counts (board), %.0f (emulator)\n",
                kPackage, worst(b.max_error_counts), worst(emulated.stats.max_error_counts));
    break;
  }
}

TEST(FeedforwardBound, EveryFeedforwardOfListingTwoInEveryModeAndPayloadIsWithinTheBoardsBound) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const int n = robot->num_actuators();
  const rt::FeedforwardBound bound(*robot);
  ASSERT_TRUE(bound.rigid_body());
  const auto model = rt::default_dynamics(*robot);
  double tightest = 1e300;   // the least room left below a bound, as a share of its width
  for (const auto mode : {rt::FeedforwardMode::Off, rt::FeedforwardMode::Paper, rt::FeedforwardMode::Full})
    for (const double declared : {0.0, kPackage}) {
      rt::IdealDriver ideal(n);
      rt::Controller::Options opt;
      opt.feedforward = std::make_shared<const rt::Feedforward>(*robot, mode);
      rt::Controller ctl(*robot, ideal, opt);
      long ticks = 0, outside = 0;
      ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
        // As the board receives it: counts, counts/s and DAC counts (NetDriver's quantisation).
        kin::Vec q(n), qd(n), lo, hi;
        std::int16_t f[kin::kMaxAxes];
        for (int i = 0; i < n; ++i) {
          const auto& a = info.actuators[static_cast<std::size_t>(i)];
          const double cpi = rt::counts_per_internal(a);
          q[i] = rt::to_counts(a, c.q[i]) / cpi;
          qd[i] = rt::to_counts(a, c.qd[i]) / cpi;
          f[i] = rt::to_dac(c.feedforward[i], model[static_cast<std::size_t>(i)].force_limit);
        }
        ++ticks;
        ASSERT_TRUE(bound.bounds(q, qd, lo, hi));
        if (bound.check(q, qd, f) >= 0) ++outside;
        for (int i = 0; i < n; ++i)
          if (hi[i] > lo[i]) tightest = std::min({tightest, (hi[i] - f[i]) / (hi[i] - lo[i]), (f[i] - lo[i]) / (hi[i] - lo[i])});
      });
      for (const auto& c : test::listing2_commands(info, declared)) ctl.submit(c);
      ctl.sync();
      EXPECT_GT(ticks, 1100);
      EXPECT_EQ(outside, 0) << rt::feedforward_mode_name(mode) << ", " << declared << " lb declared";
    }
  // Not a bound so wide that it checks nothing: some set point came within a quarter of it.
  EXPECT_LT(tightest, 0.25);
  std::printf("the least room Listing 2's feedforward left to the board's bound: %.3f of its width\n", tightest);
}

TEST(FeedforwardBound, IsNarrowerThanTheDacOnTheArmAndHoldsTheDacsRange) {
  auto robot = kin::default_robot();
  const int n = robot->num_actuators();
  const rt::FeedforwardBound bound(*robot);
  kin::Vec lo, hi;
  ASSERT_TRUE(bound.bounds(robot->home(), kin::Vec::Zero(n), lo, hi));
  int narrower = 0;
  for (int i = 0; i < n; ++i) {
    EXPECT_GE(lo[i], -32767.0);
    EXPECT_LE(hi[i], 32767.0);
    EXPECT_LE(lo[i], 0.0);   // no feedforward (off) is always accepted
    EXPECT_GE(hi[i], 0.0);
    if (hi[i] - lo[i] < 0.5 * 65534) ++narrower;
  }
  EXPECT_GE(narrower, n / 2);   // it bounds what the model can ask, not only the DAC
  // A model so strong that its bound is beyond the DAC: −32768 is still refused.
  auto axes = rt::default_dynamics(robot->info());
  for (auto& a : axes) a.inertia *= 1e6;
  const rt::FeedforwardBound wide(robot->info(), axes);
  std::vector<std::int16_t> f(static_cast<std::size_t>(n), 0);
  f[4] = -32767;
  EXPECT_EQ(wide.check(robot->home(), kin::Vec::Zero(n), f.data()), -1);
  f[4] = -32768;
  EXPECT_EQ(wide.check(robot->home(), kin::Vec::Zero(n), f.data()), 4);
}
