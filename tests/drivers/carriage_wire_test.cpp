// The carriage on the wire (protocol version 4): its block after the arm's axes in the request
// and its counts in the answer, round trip and layout; version-3 datagrams recognised and
// refused at both ends; the emulated board's checks of the carriage's set point (its travel,
// step, velocity, acceleration and feedforward, axis n + 1) and its refusal of a carriage
// moving with the arm; and the board's own stop bringing the carriage to rest by its
// deceleration law.
//
// Raw requests go to boards at time scale 32 (1 ms periods) with a long watchdog; no
// assertion is about time.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <optional>

#include "net_helpers.hpp"
#include "ups/kinematics.hpp"

using namespace ups;
using test::answer_of;
using test::exchange;
using test::counts_of;
using test::Recorded;
using test::request;
using test::Udp;

namespace {


std::uint16_t le16(const std::vector<unsigned char>& b, std::size_t at) {
  return static_cast<std::uint16_t>(b[at] | b[at + 1] << 8);
}
std::uint32_t le32(const std::vector<unsigned char>& b, std::size_t at) {
  return std::uint32_t{b[at]} | std::uint32_t{b[at + 1]} << 8 | std::uint32_t{b[at + 2]} << 16 | std::uint32_t{b[at + 3]} << 24;
}

}  // namespace

// ---- the layout ----

TEST(Wire, TheCarriageBlockFollowsTheArmsAxesAndItsCountIsAtOffset38) {
  rt::wire::Request r = request(0x1234, 9, {100, -200, 300}, false, 0, 4000, 96000);
  r.velocity = {1, 2, 3};
  r.feedforward = {-4, 5, -6};
  r.carriage_velocity = -3999;
  r.carriage_feedforward = 16383;
  const auto bytes = rt::wire::encode(r);
  ASSERT_EQ(bytes.size(), rt::wire::request_size(3, 1));
  EXPECT_EQ(bytes.size(), 44u + 10 * 4);
  EXPECT_EQ(le16(bytes, 4), 4);    // the version
  EXPECT_EQ(le16(bytes, 36), 3);   // n
  EXPECT_EQ(le16(bytes, 38), 1);   // m: version 3's reserved field
  const std::size_t at = 40 + 10 * 3;   // after the arm's axes: the same block as an axis's
  EXPECT_EQ(static_cast<std::int32_t>(le32(bytes, at)), 96000);
  EXPECT_EQ(static_cast<std::int32_t>(le32(bytes, at + 4)), -3999);
  EXPECT_EQ(static_cast<std::int16_t>(le16(bytes, at + 8)), 16383);
  EXPECT_EQ(le32(bytes, at + 10), rt::wire::crc32c(bytes.data(), at + 10));
  rt::wire::Request back;
  ASSERT_EQ(rt::wire::decode(bytes.data(), bytes.size(), back), rt::wire::Decoded::Ok);
  EXPECT_TRUE(back.carriage);
  EXPECT_EQ(back.carriage_target, 96000);
  EXPECT_EQ(back.carriage_velocity, -3999);
  EXPECT_EQ(back.carriage_feedforward, 16383);
  EXPECT_EQ(back.target, r.target);
  EXPECT_EQ(back.feedforward, r.feedforward);

  rt::wire::Answer a;
  a.nonce = 0x1234;
  a.seq = 9;
  a.period_us = 4000;
  a.measured = {7, 8, 9};
  a.carriage = true;
  a.carriage_measured = -5;
  const auto ab = rt::wire::encode(a);
  ASSERT_EQ(ab.size(), rt::wire::answer_size(3, 1));
  EXPECT_EQ(le16(ab, 34), 1);   // m: version 3's reserved field
  EXPECT_EQ(static_cast<std::int32_t>(le32(ab, 40 + 4 * 3)), -5);
  rt::wire::Answer aback;
  ASSERT_EQ(rt::wire::decode(ab.data(), ab.size(), aback), rt::wire::Decoded::Ok);
  EXPECT_TRUE(aback.carriage);
  EXPECT_EQ(aback.carriage_measured, -5);
  EXPECT_EQ(aback.measured, a.measured);

  // Without a carriage (m = 0): the same datagram as before, and it decodes without one.
  r.carriage = false;
  const auto plain = rt::wire::encode(r);
  ASSERT_EQ(plain.size(), rt::wire::request_size(3));
  EXPECT_EQ(le16(plain, 38), 0);
  ASSERT_EQ(rt::wire::decode(plain.data(), plain.size(), back), rt::wire::Decoded::Ok);
  EXPECT_FALSE(back.carriage);
  EXPECT_EQ(back.carriage_target, 0);
}

TEST(Wire, ACarriageCountOtherThanItsBlocksOrAboveOneIsMalformed) {
  rt::wire::Request r = request(1, 2, {1, 2, 3});
  auto bytes = rt::wire::encode(r);
  auto recrc = [](std::vector<unsigned char>& b) {
    const std::uint32_t c = rt::wire::crc32c(b.data(), b.size() - 4);
    for (int k = 0; k < 4; ++k) b[b.size() - 4 + k] = static_cast<unsigned char>(c >> (8 * k));
  };
  rt::wire::Request out;
  auto two = bytes;
  two[38] = 2;   // two carriages and the blocks of one: intact, but not its layout
  recrc(two);
  EXPECT_EQ(rt::wire::decode(two.data(), two.size(), out), rt::wire::Decoded::Malformed);
  auto none = bytes;
  none[38] = 0;   // no carriage, and a block too many
  recrc(none);
  EXPECT_EQ(rt::wire::decode(none.data(), none.size(), out), rt::wire::Decoded::Malformed);
  rt::wire::Answer a;
  a.measured = {1, 2};
  auto ab = rt::wire::encode(a);
  ab[34] = 1;   // a carriage's count, and no counts for it
  recrc(ab);
  rt::wire::Answer aout;
  EXPECT_EQ(rt::wire::decode(ab.data(), ab.size(), aout), rt::wire::Decoded::Malformed);
  // The largest datagram carries 64 axes and the carriage.
  r.target.assign(rt::wire::kMaxAxes, 0);
  r.velocity.assign(rt::wire::kMaxAxes, 0);
  r.feedforward.assign(rt::wire::kMaxAxes, 0);
  unsigned char buf[rt::wire::kMaxDatagram];
  EXPECT_EQ(rt::wire::encode(r, buf, sizeof buf), rt::wire::kMaxDatagram);
}

// A version-3 datagram (the same layout, reserved 0 at offsets 38 and 34, version 3, CRC
// intact) is recognised, to be refused.
TEST(Wire, AVersionThreeDatagramIsRecognisedToBeRefused) {
  rt::wire::Request r = request(3, 4, {1, 2, 3}, true, 0, 32000, std::nullopt);
  r.version = 3;
  const auto v3 = rt::wire::encode(r);
  rt::wire::Request out;
  EXPECT_EQ(rt::wire::decode(v3.data(), v3.size(), out), rt::wire::Decoded::OtherVersion);
  EXPECT_EQ(out.version, 3);
  rt::wire::Answer a;
  a.version = 3;
  a.measured = {1, 2, 3};
  const auto a3 = rt::wire::encode(a);
  rt::wire::Answer aout;
  EXPECT_EQ(rt::wire::decode(a3.data(), a3.size(), aout), rt::wire::Decoded::OtherVersion);
  EXPECT_EQ(aout.version, 3);
}

// ---- version 3 peers ----

// A version-3 controller's start at a version-4 board: not followed, answered with the
// other-version bit (in a version-4 answer, which that controller refuses in turn), counted and
// told to the operator.
TEST(ServoBoard, AVersionThreeControllerIsRefusedAndTold) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Recorded rec(info, 32, 100000);
  Udp u;
  rt::wire::Request r = request(11, 1, counts_of(info, robot->home()), true, 0, test::period_us(info, 32), std::nullopt);
  r.version = 3;
  const rt::wire::Answer a = exchange(u, rec.board.port(), r);
  EXPECT_EQ(a.version, 4);
  EXPECT_TRUE(a.status & rt::wire::kBadVersion) << a.status;
  EXPECT_TRUE(rec.wait_for("a protocol version 3 request"));
  rec.join();
  EXPECT_EQ(rec.board.stats().other_version, 1);
  EXPECT_EQ(rec.board.stats().sessions, 0);
  EXPECT_EQ(rec.board.stats().executed, 0);
}

// A version-4 controller against a version-3 board (a fake one: it answers every request with
// a version-3 answer, as such a board answers a request of another version): the start fails
// with a protocol error naming both versions, before anything moves.
TEST(NetDriver, AVersionThreeBoardIsAClearProtocolError) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Udp fake;
  std::atomic<bool> done{false};
  std::thread board([&] {
    while (!done) {
      int from = 0;
      const auto got = fake.receive(20, &from);
      if (!got) continue;
      rt::wire::Answer bad;
      bad.version = 3;
      bad.status = rt::wire::kBadVersion;
      bad.period_us = 32000;
      fake.send_to(from, rt::wire::encode(bad));
    }
  });
  rt::NetDriver net(info, rt::default_dynamics(info), "127.0.0.1", fake.port());
  EXPECT_TRUE(net.carries_carriage());
  try {
    net.start(robot->home());
    ADD_FAILURE() << "a version-3 board was started";
  } catch (const rt::DriverFault& f) {
    EXPECT_EQ(f.kind, rt::DriverFault::Kind::Protocol);
    EXPECT_NE(std::string(f.what()).find("speaks protocol version 3; this controller speaks version 4"), std::string::npos)
        << f.what();
  }
  done = true;
  board.join();
}

// ---- the board's checks of the carriage ----

namespace {

struct CarriageRefusal {
  rt::wire::Answer answer;
  rt::ServoBoard::Stats stats;
  std::vector<std::string> events;
  long samples = 0;
  double carriage_end = 0;   // the carriage's encoder after the board's own stop (in)
};

/// A session at home on a board (time scale 32: 1 ms periods), `lead` legal set points with the
/// carriage at lead_carriage(k) counts (velocity: its step per period), then the arm at home
/// with `bad` applied to the request; what the board answered and did.
CarriageRefusal refuse_carriage(int lead, const std::function<std::int32_t(int)>& lead_carriage,
                                const std::function<void(rt::wire::Request&)>& bad) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const double Tt = info.timing.tick_ms / 1000.0;
  const std::uint32_t per = test::period_us(info, 32);
  const auto home = counts_of(info, robot->home());
  Recorded rec(info, 32, 100000);
  Udp u;
  std::uint32_t seq = 1;
  EXPECT_EQ(exchange(u, rec.board.port(), request(7, seq, home, true, 0, per)).status, 0);
  auto pace = [&] { std::this_thread::sleep_for(std::chrono::microseconds(per + 100)); };
  std::int32_t last = 0;
  for (int k = 1; k <= lead; ++k) {
    pace();
    auto r = request(7, ++seq, home, false, 0, per, lead_carriage(k));
    r.carriage_velocity = static_cast<std::int32_t>(std::lround((r.carriage_target - last) / Tt));
    last = r.carriage_target;
    EXPECT_EQ(exchange(u, rec.board.port(), r).status, 0) << "lead set point " << k;
  }
  pace();
  auto r = request(7, ++seq, home, false, 0, per, last);
  bad(r);
  CarriageRefusal out;
  out.answer = exchange(u, rec.board.port(), r);
  EXPECT_TRUE(rec.wait_for("at rest"));
  rec.join();
  out.stats = rec.board.stats();
  out.events = rec.events;
  out.samples = static_cast<long>(rec.samples.size());
  out.carriage_end = rec.board.servo().measured_carriage();
  return out;
}

void expect_carriage_refused(const CarriageRefusal& r, rt::wire::Reason reason, int lead) {
  auto robot = kin::default_robot();
  const int carriage_axis = robot->num_actuators() + 1;
  EXPECT_TRUE(r.answer.status & rt::wire::kSetPointRefused) << r.answer.status;
  EXPECT_EQ(r.answer.reason, reason) << static_cast<int>(r.answer.reason);
  EXPECT_EQ(r.answer.axis, carriage_axis);
  EXPECT_EQ(r.stats.set_points_refused, 1);
  EXPECT_EQ(r.stats.executed, 2 + lead);   // the start, the lead and the refused one answered (not followed: below)
  EXPECT_EQ(r.samples - 32 * r.stats.own_cycles, 32 * lead);
  EXPECT_TRUE(r.answer.carriage);
  bool told = false;
  for (const auto& e : r.events) told = told || e.find("refused: " + std::string(rt::wire::reason_name(reason)) + ", the carriage") != std::string::npos;
  EXPECT_TRUE(told);
}

}  // namespace

TEST(ServoBoard, ACarriageTargetBeyondItsTravelIsRefused) {
  auto robot = kin::default_robot();
  const auto& c = *robot->info().carriage;
  const auto r = refuse_carriage(0, {}, [&](rt::wire::Request& q) {
    q.carriage_target = static_cast<std::int32_t>(std::lround(c.max * c.counts_per_unit)) + 2;
  });
  expect_carriage_refused(r, rt::wire::Reason::Travel, 0);
  const auto below = refuse_carriage(0, {}, [](rt::wire::Request& q) { q.carriage_target = -2; });
  expect_carriage_refused(below, rt::wire::Reason::Travel, 0);
}

TEST(ServoBoard, ACarriageStepOrVelocityBeyondItsVmaxIsRefused) {
  auto robot = kin::default_robot();
  const auto& c = *robot->info().carriage;
  const double Tt = robot->info().timing.tick_ms / 1000.0;
  // 1.25·vmax·T_t·c + 2 counts a period: 162 counts at 2 in/s.
  const auto most = static_cast<std::int32_t>(std::floor(1.25 * c.vmax * Tt * c.counts_per_unit + 2));
  const auto step = refuse_carriage(0, {}, [&](rt::wire::Request& q) { q.carriage_target = most + 1; });
  expect_carriage_refused(step, rt::wire::Reason::Step, 0);
  const auto fast = refuse_carriage(0, {}, [&](rt::wire::Request& q) {
    q.carriage_velocity = static_cast<std::int32_t>(std::ceil(1.25 * c.vmax * c.counts_per_unit + 3));
  });
  expect_carriage_refused(fast, rt::wire::Reason::Velocity, 0);
}

TEST(ServoBoard, ACarriageChangeOfStepBeyondItsAccelerationIsRefused) {
  // From rest, 1.25·ā·T_t²·c + 2 = 7.1 counts in one period is the most; 4 counts pass.
  const auto r = refuse_carriage(1, [](int) { return 4; }, [](rt::wire::Request& q) { q.carriage_target = 4 + 4 + 8; });
  expect_carriage_refused(r, rt::wire::Reason::Acceleration, 1);
}

TEST(ServoBoard, ACarriageFeedforwardBeyondItsDriveIsRefused) {
  // Holding its weight (m·g: the trajectory task's m·(c̈ + g) at rest) and none (`off`) pass
  // in the lead; the DAC's full scale, twice holding it at its largest acceleration, does not.
  auto robot = kin::default_robot();
  const auto drive = rt::carriage_drive(*robot->info().carriage);
  const std::int16_t weight = rt::to_dac(drive.weight, drive.force_limit);
  EXPECT_GT(weight, 16000);   // about half the DAC's range
  auto r = refuse_carriage(0, {}, [](rt::wire::Request& q) { q.carriage_feedforward = 32767; });
  expect_carriage_refused(r, rt::wire::Reason::Feedforward, 0);
  r = refuse_carriage(0, {}, [](rt::wire::Request& q) { q.carriage_feedforward = -32767; });
  expect_carriage_refused(r, rt::wire::Reason::Feedforward, 0);
}

// The carriage moving while an arm axis moves (the controller moves it with the arm at rest
// only): refused, axis n + 1, reason 9; and the board's own stop brings the carriage, moving at
// 40 counts a period, to rest at its dmax — 10 cycles of ramp, then 8 to settle — where the
// law puts it.
TEST(ServoBoard, ACarriageMovingWithTheArmIsRefusedAndTheBoardStopsTheCarriageWithinItsDeceleration) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const auto& c = *info.carriage;
  const double Tt = info.timing.tick_ms / 1000.0;
  // The lead accelerates the carriage by 4 counts a period per period to 40 counts a period.
  auto at = [](int k) { return 2 * k * (k + 1); };   // Σ 4j, j = 1..k
  const int lead = 10;
  const auto r = refuse_carriage(lead, at, [&](rt::wire::Request& q) {
    q.carriage_target = at(lead) + 40;
    q.carriage_velocity = static_cast<std::int32_t>(std::lround(40 / Tt));
    q.target[0] += 1;   // q1 one count on: the arm moves
  });
  expect_carriage_refused(r, rt::wire::Reason::CarriageWithArm, lead);
  // The own stop's law from the last executed target and velocity (1250 counts/s).
  double v = std::lround(40 / Tt), x = at(lead);
  int ramp = 0;
  while (v != 0) {
    const double dv = c.dmax * c.counts_per_unit * Tt;
    const double vn = std::abs(v) <= dv ? 0.0 : v - std::copysign(dv, v);
    x += (v + vn) / 2 * Tt;
    v = vn;
    ++ramp;
  }
  EXPECT_EQ(ramp, 10);
  EXPECT_EQ(r.stats.own_cycles, ramp + rt::ServoBoard::kSettleCycles);
  // The servos follow the ramp's targets to within a few counts at rest; the ramp runs on
  // v²/(2·dmax) = 195 counts beyond the last executed target (a stop at once would not).
  EXPECT_NEAR(r.carriage_end * c.counts_per_unit, x, 3.0) << "the law ends at " << x << " counts";
  EXPECT_GT(x, at(lead) + 150);
}

// Carriage moves with the arm at rest pass (the lead of the tests above); a start seats the
// carriage where it says, and refuses one beyond its travel; a request without the carriage's
// block is one the board cannot follow.
TEST(ServoBoard, AStartSeatsTheCarriageAndRefusesOneBeyondItsTravel) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const int n = robot->num_actuators();
  const std::uint32_t per = test::period_us(info, 32);
  const auto home = counts_of(info, robot->home());
  Recorded rec(info, 32, 100000);
  Udp u;
  auto a = exchange(u, rec.board.port(), request(21, 1, home, true, 0, per, -5));
  EXPECT_TRUE(a.status & rt::wire::kBadRequest) << a.status;
  EXPECT_EQ(a.reason, rt::wire::Reason::Travel);
  EXPECT_EQ(a.axis, n + 1);
  a = exchange(u, rec.board.port(), request(22, 1, home, true, 0, per, std::nullopt));
  EXPECT_TRUE(a.status & rt::wire::kBadRequest) << a.status;
  EXPECT_TRUE(a.carriage);   // the board's: the axes and the carriage it has
  EXPECT_EQ(a.measured.size(), home.size());
  a = exchange(u, rec.board.port(), request(23, 1, home, true, 0, per, 24000));   // 12 in
  EXPECT_EQ(a.status, 0);
  EXPECT_TRUE(a.carriage);
  EXPECT_EQ(a.carriage_measured, 24000);
  std::this_thread::sleep_for(std::chrono::microseconds(per + 100));
  a = exchange(u, rec.board.port(), request(23, 2, home, false, 0, per, std::nullopt));   // in the session, no block
  EXPECT_TRUE(a.status & rt::wire::kBadRequest) << a.status;
  rec.join();
  EXPECT_EQ(rec.board.stats().sessions, 1);
  EXPECT_EQ(rec.board.servo().measured_carriage(), 12.0);
}

// ---- the controller's side ----

// A carriage set point the board refuses (0.05 in in one period from rest: 100 counts where its
// acceleration allows 7) is a typed fault naming the carriage, its DriverFault axis the one
// after the actuators; and one that moves the carriage with the arm is refused by reason.
TEST(NetDriver, ACarriageSetPointTheBoardRefusesIsATypedFaultNamingTheCarriage) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const int n = robot->num_actuators();
  for (bool with_arm : {false, true}) {
    SCOPED_TRACE(with_arm ? "with the arm" : "too fast");
    Recorded rec(info);
    rt::NetDriver net(info, rt::default_dynamics(info), "127.0.0.1", rec.board.port());
    net.start_carriage(0);
    net.start(robot->home());
    rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
    c.carriage_ff = rt::carriage_drive(*info.carriage).weight;   // m·(c̈ + g) at rest, as the controller sends
    test::on_clock_thread([&] {
      test::clocked_cycle(net, c, info);
      c.tick = 1;
      if (with_arm) {
        c.carriage = 0.002;   // 4 counts: within its limits
        c.q[2] += 0.001;      // q3 two counts on at once
      } else {
        c.carriage = 0.05;
      }
      test::clocked_cycle(net, c, info);
    });
    ASSERT_TRUE(net.fault());
    const rt::DriverFault f = *net.fault();
    EXPECT_EQ(f.kind, rt::DriverFault::Kind::SetPointRefused) << f.what();
    EXPECT_EQ(f.axis, n);
    EXPECT_TRUE(f.board_stops());
    const std::string w = f.what();
    EXPECT_NE(w.find(with_arm ? "refused the set point at tick 1: the carriage, target 4 counts (0.0020 in)"
                              : "refused the set point at tick 1: the carriage, target 100 counts (0.0500 in)"),
              std::string::npos)
        << w;
    EXPECT_NE(w.find(with_arm ? "the carriage moving while an arm axis moves" : "a change of step beyond its acceleration limit"),
              std::string::npos)
        << w;
    rec.join();
    EXPECT_EQ(rec.board.stats().set_points_refused, 1);
    // Never followed: the carriage held at 0 through the cycle before and the board's stop.
    EXPECT_NEAR(rec.board.servo().measured_carriage(), 0.0, 2 / info.carriage->counts_per_unit);
  }
}

// The carriage's counts in an answer are checked as an axis's: an overflow value, a reading
// beyond its travel by more than its following-error limit, a jump its vmax cannot make.
TEST(PlausibilityCheck, TheCarriagesCountsByItsOwnLimits) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const auto& c = *info.carriage;
  const int n = robot->num_actuators();
  rt::PlausibilityCheck p(info);
  EXPECT_FALSE(p.check_carriage(0, 0));
  EXPECT_FALSE(p.check_carriage(1, 150));   // 150 counts in a cycle: 162 is the most
  auto f = p.check_carriage(2, 150 + 170);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::Implausible);
  EXPECT_EQ(f->axis, n);
  EXPECT_NE(std::string(f->what()).find("the carriage measured 320 counts (0.1600 in) after 150 counts one cycle before"),
            std::string::npos)
      << f->what();
  p.reset();
  const auto beyond = static_cast<std::int32_t>((c.max + c.following_error) * c.counts_per_unit) + 1;
  f = p.check_carriage(3, beyond);
  ASSERT_TRUE(f);
  EXPECT_NE(std::string(f->what()).find("beyond its travel"), std::string::npos) << f->what();
  f = p.check_carriage(4, rt::PlausibilityCheck::kSentinel);
  ASSERT_TRUE(f);
  EXPECT_NE(std::string(f->what()).find("overflow"), std::string::npos) << f->what();
  EXPECT_FALSE(p.check_carriage(5, static_cast<std::int32_t>(c.max * c.counts_per_unit)));
}

// A controller whose robot has a carriage against a board without one (the same robot, its
// [carriage] left out): the board cannot follow its requests, and the start fails before
// anything moves, saying so; and the reverse.
TEST(NetDriver, ACarriageOnOneEndOnlyIsAProtocolErrorAtTheStart) {
  auto robot = kin::default_robot();
  kin::RobotInfo without = robot->info();
  without.carriage.reset();
  for (bool board_has : {false, true}) {
    SCOPED_TRACE(board_has ? "the board has the carriage" : "the controller has the carriage");
    const kin::RobotInfo& board_info = board_has ? robot->info() : without;
    const kin::RobotInfo& controller_info = board_has ? without : robot->info();
    Recorded rec(board_info);
    rt::NetDriver net(controller_info, rt::default_dynamics(controller_info), "127.0.0.1", rec.board.port());
    EXPECT_EQ(net.carries_carriage(), !board_has);
    try {
      net.start(robot->home());
      ADD_FAILURE() << "started";
    } catch (const rt::DriverFault& f) {
      EXPECT_EQ(f.kind, rt::DriverFault::Kind::Protocol);
      EXPECT_NE(std::string(f.what()).find(board_has ? "cannot follow the request: it has 10 axes and a carriage, the robot 10 axes and no carriage"
                                                     : "cannot follow the request: it has 10 axes and no carriage, the robot 10 axes and a carriage"),
                std::string::npos)
          << f.what();
    }
    rec.join();
    EXPECT_EQ(rec.board.stats().sessions, 0);
  }
}
