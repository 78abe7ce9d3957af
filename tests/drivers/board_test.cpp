// The board protocol from the drivers alone: the CRC-32C and what it catches, the emulated
// board's checks of every set point and its own stop, its watchdog's deceleration sample by
// sample, and the board driver's cycle without allocation.
//
// Raw requests go to boards at time scale 1 (32 ms periods) or 32 (1 ms), whose watchdog is
// set long where a test has no business with it; a driver clocked by the test sleeps between
// clock periods. No assertion is about time.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <optional>

#include "net_helpers.hpp"
#include "ups/kinematics.hpp"

using namespace ups;
using test::answer_of;
using test::exchange;
using test::counts_of;
using test::request;
using test::Udp;
using test::Recorded;

namespace dt {
void counting(bool on);
long allocs();
long frees();
}  // namespace dt

namespace {


}  // namespace

// ---- the CRC-32C ----

TEST(Wire, Crc32cIsTheCastagnoliCheck) {
  const std::string check = "123456789";
  EXPECT_EQ(rt::wire::crc32c(reinterpret_cast<const unsigned char*>(check.data()), check.size()), 0xE3069283u);
  EXPECT_EQ(rt::wire::crc32c(nullptr, 0), 0u);
  const std::vector<unsigned char> zeros(32, 0);   // RFC 3720 B.4: 32 bytes of zeros
  EXPECT_EQ(rt::wire::crc32c(zeros.data(), zeros.size()), 0x8A9136AAu);
  EXPECT_EQ(rt::wire::crc32c_bytewise(zeros.data(), zeros.size()), 0x8A9136AAu);
  // The processor's instruction (where there is one) and the table agree, at every length
  // and alignment.
  std::mt19937 rng(5);
  std::vector<unsigned char> data(700);
  for (auto& b : data) b = static_cast<unsigned char>(rng());
  for (std::size_t off = 0; off < 9; ++off)
    for (std::size_t len = 0; len + off <= data.size(); len += 1 + len / 8)
      ASSERT_EQ(rt::wire::crc32c(data.data() + off, len), rt::wire::crc32c_bytewise(data.data() + off, len)) << off << " " << len;
}

TEST(Wire, EverySingleAndDoubleBitFlipOfARequestOrAnAnswerIsCaught) {
  auto robot = kin::default_robot();
  const auto home = counts_of(robot->info(), robot->home());
  rt::wire::Request r = request(0x5eed5eed5eedULL, 77, home, false, 0x9, 32000);
  for (std::size_t i = 0; i < home.size(); ++i) {
    r.velocity[i] = static_cast<std::int32_t>(1000 * i);
    r.feedforward[i] = static_cast<std::int16_t>(300 * i);
  }
  r.carriage_target = 24000;   // and the carriage's block
  r.carriage_velocity = -1500;
  r.carriage_feedforward = 16000;
  rt::wire::Answer a;
  a.nonce = r.nonce;
  a.seq = r.seq;
  a.period_us = 32000;
  a.measured = home;
  a.carriage = true;
  a.carriage_measured = 23999;
  const std::vector<std::vector<unsigned char>> datagrams = {rt::wire::encode(r), rt::wire::encode(a)};
  std::mt19937 rng(12);
  long flips = 0;
  for (const auto& d : datagrams) {
    const std::size_t bits = d.size() * 8;
    for (std::size_t b = 0; b < bits; ++b) {
      auto bad = d;
      bad[b / 8] ^= static_cast<unsigned char>(1u << (b % 8));
      rt::wire::Request rq;
      rt::wire::Answer an;
      const auto dr = rt::wire::decode(bad.data(), bad.size(), rq);
      const auto da = rt::wire::decode(bad.data(), bad.size(), an);
      ASSERT_NE(dr, rt::wire::Decoded::Ok) << "bit " << b;
      ASSERT_NE(da, rt::wire::Decoded::Ok) << "bit " << b;
      ++flips;
      // and a second bit anywhere else
      const std::size_t b2 = (b + 1 + rng() % (bits - 1)) % bits;
      bad[b2 / 8] ^= static_cast<unsigned char>(1u << (b2 % 8));
      ASSERT_NE(rt::wire::decode(bad.data(), bad.size(), rq), rt::wire::Decoded::Ok) << "bits " << b << ", " << b2;
      ASSERT_NE(rt::wire::decode(bad.data(), bad.size(), an), rt::wire::Decoded::Ok) << "bits " << b << ", " << b2;
    }
  }
  EXPECT_EQ(flips, static_cast<long>((datagrams[0].size() + datagrams[1].size()) * 8));
}

TEST(Wire, AVersionTwoDatagramIsRecognisedToBeRefused) {
  // Version 2: the same magics, no CRC; a request of 36 + 6n bytes with n at offset 32.
  std::vector<unsigned char> v2 = {'U', 'P', 'S', 'R', 2, 0, 1, 0};
  v2.resize(36 + 6 * 3, 0);
  v2[32] = 3;
  rt::wire::Request r;
  EXPECT_EQ(rt::wire::decode(v2.data(), v2.size(), r), rt::wire::Decoded::OtherVersion);
  EXPECT_EQ(r.version, 2);
  v2.push_back(0);   // not its layout either: damaged
  EXPECT_EQ(rt::wire::decode(v2.data(), v2.size(), r), rt::wire::Decoded::Corrupt);
  std::vector<unsigned char> a2 = {'U', 'P', 'S', 'A', 2, 0};
  a2.resize(32 + 4 * 2, 0);
  a2[28] = 2;
  rt::wire::Answer a;
  EXPECT_EQ(rt::wire::decode(a2.data(), a2.size(), a), rt::wire::Decoded::OtherVersion);
}

TEST(Wire, EncodingIntoABufferThatIsTooSmallWritesNothing) {
  rt::wire::Request r = request(1, 2, {1, 2, 3});
  unsigned char buf[rt::wire::kMaxDatagram];
  EXPECT_EQ(rt::wire::encode(r, buf, rt::wire::request_size(3, 1) - 1), 0u);   // (the carriage's block too)
  EXPECT_EQ(rt::wire::encode(r, buf, sizeof buf), rt::wire::request_size(3, 1));
  r.target.assign(rt::wire::kMaxAxes + 1, 0);
  EXPECT_EQ(rt::wire::encode(r, buf, sizeof buf), 0u);
}

// ---- the board's checks: a set point it refuses is never executed ----

namespace {

struct Refusal {
  rt::wire::Answer answer;
  std::vector<std::int32_t> bad;
  long lead = 0;
  std::vector<Recorded::Sample> samples;
  std::vector<std::string> events;
  rt::ServoBoard::Stats stats;
};

/// A session at home on a board (time scale 32: 1 ms periods), `lead` legal set points one
/// period apart, then `bad`; what the board answered and what its servos did.
/// With `plant`, the board runs that robot's own plant (rigid-body) and feedforward check;
/// without, the decoupled fallback of the default robot's RobotInfo.
Refusal refuse(const std::vector<std::vector<std::int32_t>>& lead, std::vector<std::int32_t> bad,
               std::vector<std::int16_t> ff = {}, std::vector<std::int32_t> velocity = {}, bool paced = true,
               const kin::Robot* plant = nullptr) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const std::uint32_t per = test::period_us(info, 32);
  std::optional<Recorded> made;
  if (plant) made.emplace(*plant, 32, 100000);
  else made.emplace(info, 32, 100000);
  Recorded& rec = *made;
  Udp u;
  const std::uint64_t nonce = 99;
  std::uint32_t seq = 1;
  EXPECT_EQ(exchange(u, rec.board.port(), request(nonce, seq, counts_of(info, robot->home()), true, 0, per)).status, 0);
  auto pace = [&] {   // at least a period after the last answer
    if (paced) std::this_thread::sleep_for(std::chrono::microseconds(per + 100));
  };
  for (const auto& t : lead) {
    pace();
    auto a = exchange(u, rec.board.port(), request(nonce, ++seq, t, false, 0, per));
    EXPECT_EQ(a.status, 0) << "lead set point " << seq;
  }
  pace();
  auto r = request(nonce, ++seq, bad, false, 0, per);
  if (!ff.empty()) r.feedforward = ff;
  if (!velocity.empty()) r.velocity = velocity;
  Refusal out;
  out.bad = bad;
  out.lead = static_cast<long>(lead.size());
  out.answer = exchange(u, rec.board.port(), r);
  rec.wait_for("at rest");
  rec.join();
  out.samples = rec.samples;
  out.events = rec.events;
  out.stats = rec.board.stats();
  return out;
}

void expect_refused(const Refusal& r, rt::wire::Reason reason, int axis) {
  EXPECT_TRUE(r.answer.status & rt::wire::kSetPointRefused) << r.answer.status;
  EXPECT_EQ(r.answer.reason, reason);
  EXPECT_EQ(r.answer.axis, axis);
  EXPECT_EQ(r.stats.set_points_refused, 1);
  // The servos never followed the bad set point: they ran one cycle for each legal set point
  // before it, and then only the board's own stop.
  const long per = static_cast<long>(r.samples.size()) - 32 * r.stats.own_cycles;
  EXPECT_EQ(per, 32 * r.lead);
  for (std::size_t k = 0; k < r.samples.size(); ++k) ASSERT_EQ(r.samples[k].own, static_cast<long>(k) >= 32 * r.lead);
  ASSERT_FALSE(r.events.empty());
  EXPECT_NE(r.events.back().find("at rest"), std::string::npos);
}

}  // namespace

TEST(ServoBoard, AFlippedBitInATargetIsRefusedNotExecuted) {
  // The case: q9 (never commanded) gets bit 9 of its target flipped — 512 counts,
  // 0.256 in, in one period from rest: 250 in/s² where its limit is 20. (The CRC catches the
  // flip on the wire; this is the board's own check, for a request whose CRC was made after.)
  auto robot = kin::default_robot();
  auto home = counts_of(robot->info(), robot->home());
  auto bad = home;
  bad[8] ^= 1 << 9;
  const Refusal r = refuse({home, home}, bad);
  expect_refused(r, rt::wire::Reason::Acceleration, 9);
  for (const auto& s : r.samples) EXPECT_EQ(s.target[8], home[8]);
}

TEST(ServoBoard, ATargetBeyondTravelIsRefused) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  auto home = counts_of(info, robot->home());
  auto bad = home;
  bad[0] = rt::to_counts(info.actuators[0], info.actuators[0].max) + 2;
  expect_refused(refuse({}, bad), rt::wire::Reason::Travel, 1);
}

TEST(ServoBoard, AStepBeyondVmaxIsRefused) {
  // q7 (100 counts/deg, vmax 45 deg/s, amax 90 deg/s²): at most 182 counts a period and a
  // change of 13.5; it accelerates by 13 counts a period until a step passes 182.
  auto robot = kin::default_robot();
  auto t = counts_of(robot->info(), robot->home());
  std::vector<std::vector<std::int32_t>> lead;
  int step = 0;
  while (step + 13 <= 182) {
    step += 13;
    t[6] += step;
    lead.push_back(t);
  }
  auto bad = t;
  bad[6] += step + 13;   // a change within the acceleration limit, a step beyond vmax
  expect_refused(refuse(lead, bad), rt::wire::Reason::Step, 7);
}

TEST(ServoBoard, AVelocityBeyondVmaxIsRefused) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  auto home = counts_of(info, robot->home());
  std::vector<std::int32_t> v(home.size(), 0);
  v[3] = rt::to_counts(info.actuators[3], 2 * info.actuators[3].vmax);   // counts/s
  expect_refused(refuse({home}, home, {}, v), rt::wire::Reason::Velocity, 4);
}

TEST(ServoBoard, AFeedforwardBeyondTheAxisDynamicsIsRefused) {
  auto robot = kin::default_robot();
  auto home = counts_of(robot->info(), robot->home());
  std::vector<std::int16_t> ff(home.size(), 0);
  ff[0] = 8192;                 // q1 holds its gravity: a quarter of its force limit
  ff[1] = 8192;
  ff[2] = 8192;
  ff[4] = -32767;               // q5 pushed with its whole force: no set point needs it
  expect_refused(refuse({home}, home, ff), rt::wire::Reason::Feedforward, 5);
}

TEST(ServoBoard, AFeedforwardBeyondTheRigidBodyModelAtTheSetPointIsRefused) {
  // A board with the UPSarm's own plant checks the feedforward against its rigid-body model
  // at the set point (FeedforwardBound): at home, at rest, every axis at the top of its
  // bound is followed; one DAC count more on one axis is refused, reason 4, that axis.
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const int n = robot->num_actuators();
  const rt::FeedforwardBound bound(*robot);
  ASSERT_TRUE(bound.rigid_body());
  auto home = counts_of(info, robot->home());
  kin::Vec q(n), lo, hi;
  for (int i = 0; i < n; ++i) q[i] = home[static_cast<std::size_t>(i)] / rt::counts_per_internal(info.actuators[static_cast<std::size_t>(i)]);
  ASSERT_TRUE(bound.bounds(q, kin::Vec::Zero(n), lo, hi));
  int axis = -1;   // the axis whose bound is furthest inside the DAC's range
  for (int i = 0; i < n; ++i)
    if (axis < 0 || hi[i] < hi[axis]) axis = i;
  ASSERT_LT(hi[axis], 32000.0);
  std::vector<std::int16_t> top(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) top[static_cast<std::size_t>(i)] = static_cast<std::int16_t>(std::floor(hi[i]));

  Recorded rec(*robot, 32, 100000);
  Udp u;
  const std::uint32_t per = test::period_us(info, 32);
  ASSERT_EQ(exchange(u, rec.board.port(), request(7, 1, home, true, 0, per)).status, 0);
  auto r = request(7, 2, home, false, 0, per);
  r.feedforward = top;
  std::this_thread::sleep_for(std::chrono::microseconds(per + 100));
  EXPECT_EQ(exchange(u, rec.board.port(), r).status, 0);   // at its bound: followed
  r = request(7, 3, home, false, 0, per);
  r.feedforward = top;
  ++r.feedforward[static_cast<std::size_t>(axis)];
  std::this_thread::sleep_for(std::chrono::microseconds(per + 100));
  const auto a = exchange(u, rec.board.port(), r);
  EXPECT_TRUE(a.status & rt::wire::kSetPointRefused) << a.status;
  EXPECT_EQ(a.reason, rt::wire::Reason::Feedforward);
  EXPECT_EQ(a.axis, axis + 1);
  rec.wait_for("at rest");
  rec.join();
  EXPECT_EQ(rec.board.stats().set_points_refused, 1);
  // The servos ran the one set point they followed, then only the board's own stop.
  ASSERT_GE(rec.samples.size(), 32u);
  for (std::size_t k = 0; k < rec.samples.size(); ++k) EXPECT_EQ(rec.samples[k].own, k >= 32) << k;
}

TEST(ServoBoard, AFeedforwardOutsideTheDacsRangeIsRefusedByTheRigidBodyBoard) {
  // −32768: no controller sends it (to_dac clamps to ±32767).
  auto robot = kin::default_robot();
  auto home = counts_of(robot->info(), robot->home());
  std::vector<std::int16_t> ff(home.size(), 0);
  ff[6] = -32768;
  expect_refused(refuse({home}, home, ff, {}, true, robot.get()), rt::wire::Reason::Feedforward, 7);
}

TEST(ServoBoard, SetPointsFasterThanItsPeriodAreRefused) {
  // Back to back, no pacing: the law lets kBurstPeriods + 1 through, then refuses.
  auto robot = kin::default_robot();
  auto home = counts_of(robot->info(), robot->home());
  std::vector<std::vector<std::int32_t>> lead(rt::ServoBoard::kBurstPeriods + 1, home);
  const Refusal r = refuse(lead, home, {}, {}, false);
  expect_refused(r, rt::wire::Reason::Pacing, 0);
}

TEST(ServoBoard, ARefusedSetPointIsToldToEveryLaterRequestUntilANewSession) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const std::uint32_t per = test::period_us(info, 32);
  Recorded rec(info, 32, 100000);
  Udp u;
  auto home = counts_of(info, robot->home());
  ASSERT_EQ(exchange(u, rec.board.port(), request(5, 1, home, true, 0, per)).status, 0);
  auto bad = home;
  bad[2] += 5000;
  auto a = exchange(u, rec.board.port(), request(5, 2, bad, false, 0, per));
  EXPECT_TRUE(a.status & rt::wire::kSetPointRefused);
  EXPECT_EQ(a.reason, rt::wire::Reason::Step);   // 5000 counts: beyond a period's 4586 at vmax
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  a = exchange(u, rec.board.port(), request(5, 3, home, false, 0, per));   // a legal one: not followed either
  EXPECT_TRUE(a.status & rt::wire::kSetPointRefused);
  EXPECT_EQ(a.reason, rt::wire::Reason::Step);
  EXPECT_EQ(a.axis, 3);
  rec.join();
  EXPECT_EQ(rec.board.stats().set_points_refused, 1);
}

// ---- the board driver: refusals reported, typed ----

TEST(NetDriver, ASetPointTheBoardRefusesIsATypedFaultAndTheBoardStops) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Recorded rec(info);
  rt::NetDriver net(info, rt::default_dynamics(info), "127.0.0.1", rec.board.port());
  net.start(robot->home());
  const int n = robot->num_actuators();
  rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
  test::on_clock_thread([&] {
    test::clocked_cycle(net, c, info);
    c.tick = 1;
    c.q[2] += 0.5;   // q3 half an inch in one period from rest
    test::clocked_cycle(net, c, info);
  });
  ASSERT_TRUE(net.fault());
  const rt::DriverFault f = *net.fault();
  EXPECT_EQ(f.kind, rt::DriverFault::Kind::SetPointRefused) << f.what();
  EXPECT_EQ(f.axis, 2);
  EXPECT_TRUE(f.board_stops());
  EXPECT_FALSE(f.controlled_stop_possible());
  const std::string w = f.what();
  EXPECT_NE(w.find("refused the set point at tick 1: actuator 3 (q3), target "), std::string::npos) << w;
  EXPECT_NE(w.find("a change of step beyond its acceleration limit"), std::string::npos) << w;
  EXPECT_NE(w.find("brings the axes to rest itself"), std::string::npos) << w;
}

TEST(NetDriver, ABoardAtAnotherTimeScaleIsRefusedAtTheStart) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Recorded rec(info, 1.0);
  rt::NetDriver net(info, {}, "127.0.0.1", rec.board.port(), 200, 8.0);
  try {
    net.start(robot->home());
    FAIL() << "expected a protocol fault";
  } catch (const rt::DriverFault& e) {
    EXPECT_EQ(e.kind, rt::DriverFault::Kind::Protocol);
    EXPECT_NE(std::string(e.what()).find("runs a trajectory period of 32.000 ms of wall time, this controller 4.000 ms"),
              std::string::npos)
        << e.what();
  }
}

TEST(NetDriver, NeverSendsFasterThanItsPeriod) {
  // A caller whose clock runs wild (no clock periods between sends, no wall time): the
  // driver lets the law's burst through and refuses the next send, typed, without sending it.
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Recorded rec(info, 1.0, 100000);
  rt::NetDriver net(info, {}, "127.0.0.1", rec.board.port());
  net.start(robot->home());
  const int n = robot->num_actuators();
  rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
  int sent = 0;
  for (; sent < 10 && !net.fault(); ++sent) {
    c.tick = sent;
    net.send(c);
    // The answer, in clock periods of no length (they never end the cycle) ...
    for (int k = 0; k < 20000 && !net.answered(); ++k) {
      std::this_thread::sleep_for(std::chrono::microseconds(50));
      net.clock(0.0);
    }
    // ... then the cycle's clock periods, all at once.
    for (int k = 0; k < 32 && !net.fault(); ++k) net.clock(0.001);
  }
  ASSERT_TRUE(net.fault());
  EXPECT_EQ(net.fault()->kind, rt::DriverFault::Kind::Pacing) << net.fault()->what();
  EXPECT_EQ(sent, rt::NetDriver::kBurstPeriods + 2);   // the first, the burst, and the one refused
  rec.join();
  EXPECT_EQ(rec.board.stats().set_points_refused, 0);   // the board never saw one too early
  EXPECT_EQ(rec.board.requests(), 1 + rt::NetDriver::kBurstPeriods + 1);
}

TEST(NetDriver, ACycleTheClockSqueezedMayBeAnsweredInTheNextOnceInARow) {
  // A clock catching up runs a cycle's periods back to back: no wall time for the round trip.
  // That cycle's answer may come in the next one; a squeezed cycle while another request is
  // still open is a lost link.
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Recorded rec(info, 1.0, 100000);
  rt::NetDriver net(info, {}, "127.0.0.1", rec.board.port());
  net.start(robot->home());
  const int n = robot->num_actuators();
  rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
  auto squeezed = [&] {
    net.send(c);
    for (int k = 0; k < 32; ++k) net.clock(0.001);   // all at once
    ++c.tick;
  };
  test::on_clock_thread([&] {
    squeezed();
    EXPECT_FALSE(net.fault());
    EXPECT_EQ(net.squeezed_cycles(), 1);
    std::this_thread::sleep_for(std::chrono::milliseconds(32));   // the pacing law's period
    test::clocked_cycle(net, c, info);                            // a cycle with its wall time
    ++c.tick;
    EXPECT_FALSE(net.fault());
    EXPECT_TRUE(net.answered());
  });
  EXPECT_EQ(rec.board.stats().set_points_refused, 0);
  // The board gone: a squeezed cycle is let through once, the next one with the first still
  // open is the lost link.
  rec.join();
  test::on_clock_thread([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(32));
    squeezed();
    EXPECT_FALSE(net.fault());
    std::this_thread::sleep_for(std::chrono::milliseconds(32));
    squeezed();
  });
  ASSERT_TRUE(net.fault());
  EXPECT_EQ(net.fault()->kind, rt::DriverFault::Kind::LinkLost) << net.fault()->what();
  EXPECT_NE(std::string(net.fault()->what()).find("ms of wall time passed"), std::string::npos);
  EXPECT_EQ(net.squeezed_cycles(), 2);
}

// ---- the watchdog ----

TEST(ServoBoard, ALostLinkBringsTheAxesToRestWithinTheirDeceleration) {
  // q3 accelerates at 20 in/s² to 11.4 in/s, runs on, and the controller falls silent
  // (the driver is alive but sends nothing more: no end of session). The board's watchdog
  // fires after 3 periods and brings q3 to rest at its dmax (57.3 in/s²), every other axis
  // staying where it is.
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const double scale = 8;
  Recorded rec(info, scale, rt::ServoBoard::kWatchdogPeriods);
  const auto model = rt::default_dynamics(info);
  rt::NetDriver net(info, model, "127.0.0.1", rec.board.port(), 200, scale);
  net.start(robot->home());
  const int n = robot->num_actuators();
  const double T = info.timing.tick_ms / 1000.0, a = 20.0, vtop = 11.4;
  const auto& q3 = info.actuators[2];
  const double c3 = rt::counts_per_internal(q3);
  rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
  c.feedforward = kin::Vec::Zero(n);
  double v = 0;
  long tick = 0;
  test::on_clock_thread([&] {
  for (; tick < 40; ++tick) {   // 0.57 s of acceleration, then constant speed
    const double v1 = std::min(vtop, v + a * T);
    c.tick = tick;
    c.qdd = kin::Vec::Zero(n);
    c.qdd[2] = (v1 - v) / T;
    c.q[2] += (v + v1) / 2 * T;
    c.qd = kin::Vec::Zero(n);
    c.qd[2] = v1;
    c.feedforward = rt::feedforward(model, c.qd, c.qdd);
    v = v1;
    test::clocked_cycle(net, c, info, scale);
    ASSERT_FALSE(net.fault()) << "tick " << tick << ": " << net.fault()->what();
  }
  });
  ASSERT_FALSE(net.fault());
  ASSERT_NEAR(v, vtop, 1e-12);
  const std::int32_t last_target = rt::to_counts(q3, c.q[2]);
  // Silence. The board tells when its axes are at rest.
  ASSERT_TRUE(rec.wait_for("at rest")) << "no stop";
  {
    std::lock_guard<std::mutex> lock(rec.mu);
    ASSERT_TRUE(std::any_of(rec.events.begin(), rec.events.end(),
                            [](const std::string& e) { return e.find("the link is lost") != std::string::npos; }));
  }
  // The next request of the session is told the arm was stopped on a lost link: typed.
  c.tick = tick;
  test::on_clock_thread([&] { test::clocked_cycle(net, c, info, scale); });
  ASSERT_TRUE(net.fault());
  EXPECT_EQ(net.fault()->kind, rt::DriverFault::Kind::LostLinkStop) << net.fault()->what();
  EXPECT_TRUE(net.fault()->board_stops());
  EXPECT_NE(std::string(net.fault()->what()).find("stopped the arm on a lost link"), std::string::npos);
  rec.join();
  const auto st = rec.board.stats();
  EXPECT_EQ(st.watchdog_stops, 1);

  // The board's own cycles: its targets decelerate q3 at dmax from the last commanded speed.
  std::vector<std::int32_t> own_targets;   // q3's target per own cycle
  std::vector<double> y;                   // q3's encoder, every sample from the last controller cycle on
  const int per = static_cast<int>(std::lround(info.timing.tick_ms / info.timing.servo_ms));
  std::size_t first_own = rec.samples.size();
  for (std::size_t k = 0; k < rec.samples.size(); ++k)
    if (rec.samples[k].own) {
      first_own = k;
      break;
    }
  ASSERT_LT(first_own, rec.samples.size());
  ASSERT_GE(first_own, static_cast<std::size_t>(2 * per));
  for (std::size_t k = first_own; k < rec.samples.size(); k += per) own_targets.push_back(rec.samples[k].target[2]);
  for (std::size_t k = first_own - 2 * per; k < rec.samples.size(); ++k) y.push_back(rec.samples[k].measured[2] * c3);
  for (const auto& s : rec.samples)   // no other axis moved
    for (int i = 0; i < n; ++i) {
      if (i != 2) {
        ASSERT_EQ(s.target[i], rt::to_counts(info.actuators[i], robot->home()[i]));
      }
    }
  ASSERT_EQ(st.own_cycles, static_cast<long>(own_targets.size()));
  const double dmax = q3.dmax * c3;   // counts/s²
  // The law: v(j) = v(j−1) − dmax·T until rest, x(j) = x(j−1) + (v(j−1) + v(j))·T/2, from
  // the last target and the last commanded speed; each own target is that, rounded.
  {
    double x = last_target, vl = vtop * c3;
    for (std::size_t j = 0; j < own_targets.size(); ++j) {
      const double vn = vl <= dmax * T ? 0.0 : vl - dmax * T;
      x += (vl + vn) / 2 * T;
      vl = vn;
      ASSERT_NEAR(own_targets[j], x, 1.0) << "own cycle " << j;
    }
  }
  // So no trajectory period changes q3's speed by more than dmax·T (the second difference
  // of its targets, from the controller's last two on, ± 2 counts of rounding).
  {
    std::vector<double> t = {static_cast<double>(last_target) - vtop * T * c3, static_cast<double>(last_target)};
    for (std::int32_t x : own_targets) t.push_back(x);
    for (std::size_t j = 2; j < t.size(); ++j) {
      ASSERT_LE(t[j - 1] - t[j - 2] - (t[j] - t[j - 1]), dmax * T * T + 2) << "own cycle " << j - 2;
      ASSERT_GE(t[j] - t[j - 1], -2) << "it never reverses";
    }
  }
  const double ts = vtop / q3.dmax;   // 0.199 s: 7 cycles of ramp, then the settling ones
  const int ramp = static_cast<int>(std::ceil(ts / T - 1e-9));
  ASSERT_EQ(own_targets.size(), static_cast<std::size_t>(ramp + rt::ServoBoard::kSettleCycles));
  for (int j = ramp; j < static_cast<int>(own_targets.size()); ++j) EXPECT_EQ(own_targets[j], own_targets[ramp - 1]) << j;
  // The stop's length: v²/(2·dmax) = 1.134 in, give or take a cycle's rounding.
  const double distance = (own_targets.back() - last_target) / c3;
  EXPECT_NEAR(distance, vtop * vtop / (2 * q3.dmax), vtop * T / 2);
  // And the arm itself, sample by sample: its speed over each trajectory period never drops
  // faster than dmax (10 % for the servo's lag, 2 counts of encoder quantisation), and it
  // comes to rest where the targets did.
  for (std::size_t k = 2 * per; k < y.size(); ++k) {
    const double v_now = (y[k] - y[k - per]) / T, v_before = (y[k - per] - y[k - 2 * per]) / T;
    ASSERT_LE(v_before - v_now, 1.10 * dmax * T + 2 * 2 / T) << "sample " << k << " of the stop";
  }
  EXPECT_NEAR(y.back(), own_targets.back(), 3);
  EXPECT_NEAR(y.back(), y[y.size() - 1 - per], 1);   // at rest
}

// ---- no allocation on the clock ----

TEST(NetDriver, ACycleAllocatesAndFreesNothing) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const double scale = 8;
  test::Served s(info, rt::ServoBoard::kTakeoverSeconds, false, scale);
  const auto model = rt::default_dynamics(info);
  rt::NetDriver net(info, model, "127.0.0.1", s.board.port(), 200, scale);
  net.start(robot->home());
  const int n = robot->num_actuators();
  rt::Command c{0, robot->home(), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
  c.feedforward = kin::Vec::Zero(n);
  const int clocks = static_cast<int>(std::lround(info.timing.tick_ms / info.timing.clock_ms));
  const double dt = info.timing.clock_ms / 1000.0;
  const auto step = std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(dt / scale));
  double sum = 0;
  long cycles = 0;
  long allocs = -1, frees = -1;
  test::on_clock_thread([&] {
  auto next = std::chrono::steady_clock::now();
  for (long tick = 0; tick < 60; ++tick) {
    if (tick == 10) dt::counting(true);   // after a few cycles: the first answer's check sets its storage up
    c.tick = tick;
    c.q[2] += 0.0005 * std::min<long>(tick, 5);   // q3 moving, a count more each tick up to 5
    c.qd[2] = 0.0005 * std::min<long>(tick, 5) / 0.032;
    net.send(c);
    for (int k = 0; k < clocks; ++k) {
      next += step;
      std::this_thread::sleep_until(next);
      net.clock(dt);
    }
    const kin::Vec& m = net.measured();
    sum += m[2];
    if (net.fault()) break;
    ++cycles;
  }
  dt::counting(false);
  allocs = dt::allocs();   // this thread's
  frees = dt::frees();
  });
  ASSERT_FALSE(net.fault()) << net.fault()->what();
  EXPECT_EQ(cycles, 60);
  EXPECT_GT(sum, 0);
  EXPECT_EQ(allocs, 0);
  EXPECT_EQ(frees, 0);
}
