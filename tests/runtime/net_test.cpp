// The servo-board protocol over loopback UDP: the same run through NetDriver and an emulated
// ServoBoard as through the ServoEmulator directly; a board that does not answer is an error.
// Sessions and sequence numbers: datagrams injected from another socket, retransmissions,
// a tripped board. A scripted fake board: frozen, offset and overflowing encoders stop the run
// with the right typed fault. The wire format's round trip and its refusal of what is not
// a whole datagram of this version.
//
// A board runs on the clock: every run through one is a real-time run, at kNetScale (a 4 ms
// trajectory period of wall time), the board at the same scale. No assertion here is about
// time: loopback timeouts are generous, and a test that needs time to pass (a takeover) waits
// several times longer than the board's threshold.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <cstring>
#include <functional>
#include <limits>
#include <optional>
#include <random>
#include <thread>

#include "listing1.hpp"
#include "../drivers/net_helpers.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;
using test::Udp;
using test::Served;
using test::request;
using test::counts_of;
using test::answer_of;
using test::kNetScale;

namespace {

struct Outcome {
  std::vector<rt::SegmentReport> report;
  std::vector<kin::Vec> measured;   // from the first tick of the motion
  long lead = 0;                    // ticks at rest before it: the clock runs from the start, so
                                    // how many pass before the plan comes depends on the machine
  long squeezed = 0;                // cycles the clock squeezed (late, catching up): their answer
                                    // came a cycle late, the controller read the one before
  long ticks() const { return lead + static_cast<long>(measured.size()); }
};

/// Two runs of the same motion: the same measured positions tick by tick from its start to
/// the plan's end and as long as both ran, within the servos' settling during the lead at
/// rest (test::kSettlingCounts). After the plan's end the arm is commanded at rest and the
/// servos settle; how many of those ticks pass before the clock stops depends on the machine.
void expect_same_motion(const kin::RobotInfo& info, const Outcome& a, const Outcome& b) {
  ASSERT_FALSE(b.report.empty());
  const std::size_t n = std::min(a.measured.size(), b.measured.size());
  const long planned = b.report.back().end_tick - b.report.front().start_tick;
  ASSERT_GE(static_cast<long>(n), planned - 1);   // all but the first tick, at the seat
  for (std::size_t k = 0; k < n; ++k)
    ASSERT_LE(test::apart_reading(info, a.measured, b.measured, k, a.squeezed + b.squeezed > 0), test::kSettlingCounts + 1e-6)
        << "tick " << k << " of the motion: " << a.measured[k].transpose() << " against " << b.measured[k].transpose()
        << " (squeezed cycles " << a.squeezed << ", " << b.squeezed << ")";
}

/// What the board's servo ran beyond one cycle of samples per tick on the wire (the start's):
/// the same in two runs unless a cycle ran twice or not at all.
long extra_samples(long samples, const Outcome& o, const kin::RobotInfo& info) {
  const long per_tick = std::lround(info.timing.tick_ms / info.timing.servo_ms);
  return samples - per_tick * o.ticks();
}

/// Listing 1 (continuous) on `d`: on the clock at `scale` (a board's), or in virtual time (0).
Outcome run(const kin::Robot& robot, rt::Driver& d, const std::vector<rt::AxisDynamics>& model,
            std::function<void(long tick)> each_tick = {}, double scale = kNetScale) {
  rt::Controller::Options opt;
  opt.dynamics = model;
  opt.realtime = scale > 0;
  if (scale > 0) {
    opt.time_scale = scale;
    d.start(robot.home());   // before the clock, as upsrun does (the controller's own start then changes nothing)
  }
  // What the clock thread's on_tick writes outlives the controller (its clock runs until the
  // controller is gone).
  Outcome o;
  bool moving = false;
  std::optional<kin::Vec> seated;
  rt::Controller ctl(robot, d, opt);
  ctl.on_tick([&](const rt::Command& c, const kin::Vec& m) {
    if (each_tick) each_tick(c.tick);
    if (!seated) seated = c.q;
    // From the first set point that leaves the seated position: the first segment's tick 0
    // (at the seated position) may run or, the segment coming as the clock reaches it, be
    // among the ticks at rest.
    if (!moving && (c.segment == 0 || c.q == *seated)) {
      ++o.lead;
      return;
    }
    moving = true;
    o.measured.push_back(m);
  });
  auto plan = [&] {
    for (const auto& c : test::listing1_commands(robot.info(), {true})) ctl.submit(c);
    ctl.set_output(3, true, {});
    ctl.dwell(0.1);
    ctl.sync();
  };
  if (scale > 0) test::on_planning_thread(plan);
  else plan();
  o.report = ctl.report();
  if (auto* net = dynamic_cast<rt::NetDriver*>(&d)) o.squeezed = net->squeezed_cycles();
  return o;
}

/// Runs `attempt` (a whole run through a board, from the board up) until its link holds, at
/// most test::kLinkAttempts times: a link the machine's load lost (test::lost_link) is a
/// legitimate outcome of a real-time run, not what these tests are about; each lost attempt
/// must have ended in that typed fault, with the arm left to the board's own stop.
template <class F>
void linked(F&& attempt) {
  for (int k = 1;; ++k) {
    try {
      attempt();
      return;
    } catch (const rt::Stopped& e) {
      if (!e.report.fault || !test::lost_link(*e.report.fault) || k == test::kLinkAttempts) throw;
      EXPECT_FALSE(e.report.controlled) << e.what();
      EXPECT_FALSE(e.report.fault->controlled_stop_possible()) << e.what();
    } catch (const rt::DriverFault& f) {
      if (!test::lost_link(f) || k == test::kLinkAttempts) throw;
      EXPECT_FALSE(f.controlled_stop_possible()) << f.what();
    }
  }
}

/// The first protocol's start request ("UPSq", no nonce), as an old controller sends it.
std::vector<unsigned char> version1_start(int axes) {
  std::vector<unsigned char> b;
  auto put = [&](auto v) {
    for (std::size_t k = 0; k < sizeof v; ++k) b.push_back(static_cast<unsigned char>(static_cast<std::uint64_t>(v) >> (8 * k)));
  };
  put(std::uint32_t{0x71535055});
  put(std::uint32_t{1});
  put(std::int64_t{0});
  put(static_cast<std::uint16_t>(axes));
  put(std::uint16_t{1});
  put(std::uint32_t{0});
  for (int i = 0; i < axes; ++i) {
    put(std::int32_t{0});
    put(std::int16_t{0});
  }
  return b;
}

}  // namespace

namespace {

/// Listing 1 through an emulated board (loopback plug, default dynamics), undisturbed: the
/// reference the disturbed runs are compared with. Run once per test program: the board is
/// cycle-driven, so the same set points give the same answers, bit for bit.
struct CleanRun {
  Outcome outcome;
  long samples = 0, executed = 0;
  bool input3 = false;
};
const CleanRun& clean_run() {
  static const CleanRun clean = [] {
    auto robot = kin::default_robot();
    const auto& info = robot->info();
    const auto model = rt::default_dynamics(info);
    CleanRun c;
    linked([&] {
      Served s(info, rt::ServoBoard::kTakeoverSeconds, true, kNetScale);
      {
        rt::NetDriver net(info, model, "127.0.0.1", s.board.port(), 200, kNetScale);
        c.outcome = run(*robot, net, model);
        c.input3 = net.input(3);   // output 3 went to the board and came back on its input
      }
      s.join();
      c.samples = s.board.servo().samples();
      c.executed = s.board.requests();
    });
    return c;
  }();
  return clean;
}

}  // namespace

TEST(NetDriver, ListingOneThroughTheBoardMatchesTheEmulator) {
  auto robot = kin::default_robot();
  rt::ServoEmulator local(robot->info());
  local.io().set_loopback(true);
  Outcome direct = run(*robot, local, local.model(), {}, 0);
  const CleanRun& net = clean_run();
  const Outcome& over_net = net.outcome;
  EXPECT_TRUE(net.input3);   // output 3 went to the board and came back on its input
  ASSERT_EQ(over_net.report.size(), 2u);
  EXPECT_EQ(over_net.report[1].end_tick, 245);
  // On the clock the run may end later than in virtual time (the clock runs on after the
  // plan's end until it stops: how many ticks depends on the machine), with the arm at rest
  // where the direct run left it.
  ASSERT_GE(over_net.measured.size(), direct.measured.size());
  const double count = 1.0 / 2000;
  // + the start, and the set point of a cycle the clock may have begun as the controller ended.
  EXPECT_GE(net.executed, over_net.ticks() + 1);
  EXPECT_LE(net.executed, over_net.ticks() + 2);
  // Feedforward crosses the wire as 16-bit DAC counts: a few encoder counts at most.
  // (A cycle the clock squeezed catching up has its answer a cycle late: the controller read
  // the one before.)
  for (std::size_t k = 0; k < direct.measured.size(); ++k) {
    double d = (over_net.measured[k] - direct.measured[k]).cwiseAbs().maxCoeff();
    if (over_net.squeezed > 0 && k > 0) d = std::min(d, (over_net.measured[k] - direct.measured[k - 1]).cwiseAbs().maxCoeff());
    ASSERT_LE(d, 3 * count + 1e-9) << "tick " << k << " (squeezed cycles: " << over_net.squeezed << ")";
  }
  for (std::size_t k = direct.measured.size(); k < over_net.measured.size(); ++k)
    ASSERT_LE((over_net.measured[k] - direct.measured.back()).cwiseAbs().maxCoeff(), 3 * count + 1e-9)
        << "tick " << k << " after the plan's end";
}

TEST(NetDriver, ABoardThatDoesNotAnswerIsAnError) {
  auto robot = kin::default_robot();
  int port;
  {
    rt::ServoBoard probe(robot->info());   // a port nobody will listen on after this
    port = probe.port();
  }
  rt::NetDriver net(robot->info(), rt::default_dynamics(robot->info()), "127.0.0.1", port, 20, kNetScale);
  try {
    net.start(robot->home());
    FAIL() << "expected a DriverError";
  } catch (const rt::DriverError& e) {
    EXPECT_NE(std::string(e.what()).find("no answer from the board at 127.0.0.1:" + std::to_string(port)),
              std::string::npos)
        << e.what();
  }
}

TEST(NetDriver, ABadAddressIsAnError) {
  auto robot = kin::default_robot();
  EXPECT_THROW(rt::NetDriver(robot->info(), {}, "not-an-address", 5000), rt::DriverError);
  EXPECT_THROW(rt::NetDriver(robot->info(), {}, "127.0.0.1", 70000), rt::DriverError);
}

// ---- sessions and sequence numbers ----

TEST(ServoBoard, DatagramsInjectedIntoARunningSessionChangeNothing) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const auto model = rt::default_dynamics(info);
  // The run undisturbed.
  const CleanRun& clean = clean_run();
  // The same run while an intruder on another port sends, every 25 ticks, a start of its
  // own, a start and a set point with the session's nonce and the next seq, a replay of the
  // last request, a request with a random nonce, garbage and a version-1 start. (From its
  // own thread: the tick callback runs on the controller's clock.)
  linked([&] {
    Served s(info, rt::ServoBoard::kTakeoverSeconds, true, kNetScale);
    rt::NetDriver net(info, model, "127.0.0.1", s.board.port(), 200, kNetScale);
    Udp intruder;
    std::atomic<int> due{0};
    std::atomic<bool> done{false};
    std::atomic<std::uint64_t> nonce_at{0};
    std::atomic<std::uint32_t> seq_at{0};
    int rounds = 0, refused_answers = 0;
    const auto home = counts_of(info, robot->home());
    std::thread attacker([&] {
      std::mt19937_64 rng(7);
      while (!done || due > 0) {
        if (due == 0) {
          std::this_thread::sleep_for(std::chrono::microseconds(200));
          continue;
        }
        --due;
        ++rounds;
        const std::uint64_t nonce = nonce_at;
        const std::uint32_t seq = seq_at;
        auto far = home;
        far[2] += 20000;   // q3 10 in away: obeyed, it would move the arm or trip the servos
        const std::uint32_t per = test::period_us(info, kNetScale);
        intruder.send_to(s.board.port(), rt::wire::encode(request(rng() | 1, 1, far, true, 0, per)));
        intruder.send_to(s.board.port(), rt::wire::encode(request(nonce, seq + 1, far, true, 0, per)));
        intruder.send_to(s.board.port(), rt::wire::encode(request(nonce, seq + 1, far, false, 0, per)));
        intruder.send_to(s.board.port(), rt::wire::encode(request(nonce, seq, far, false, 0, per)));
        intruder.send_to(s.board.port(), rt::wire::encode(request(rng() | 1, seq + 1, far, false, 0, per)));
        intruder.send_to(s.board.port(), {1, 2, 3, 4, 5});
        intruder.send_to(s.board.port(), version1_start(static_cast<int>(info.actuators.size())));
        // The two starts are refused, and told so (with their own nonce and seq).
        for (int k = 0; k < 2; ++k)
          if (auto a = intruder.receive()) {
            const auto ans = answer_of(*a);
            if (ans.status & rt::wire::kRefused) ++refused_answers;
          }
      }
    });
    Outcome attacked;
    try {
      attacked = run(*robot, net, model, [&](long tick) {
        if (tick % 25 != 12) return;
        nonce_at = net.session_nonce();
        seq_at = net.last_seq();
        ++due;
      });
    } catch (...) {
      done = true;
      attacker.join();
      throw;
    }
    done = true;
    attacker.join();
    EXPECT_TRUE(net.input(3));
    s.join();
    ASSERT_GT(rounds, 5);
    EXPECT_EQ(refused_answers, 2 * rounds);
    // The run's set points and what the board did are those of the undisturbed run, exactly.
    expect_same_motion(info, attacked, clean.outcome);
    EXPECT_EQ(extra_samples(s.board.servo().samples(), attacked, info), extra_samples(clean.samples, clean.outcome, info));
    const auto st = s.board.stats();
    EXPECT_EQ(st.executed - attacked.ticks(), clean.executed - clean.outcome.ticks());
    EXPECT_EQ(st.sessions, 1);
    EXPECT_EQ(st.refused, 2 * rounds);
    EXPECT_EQ(st.out_of_session, 3 * rounds);
    EXPECT_EQ(st.malformed, rounds);
    EXPECT_EQ(st.other_version, rounds);
    // Every retransmission the board saw was the controller's own (on a busy machine an answer
    // may come after a quarter of a cycle), and every answer it dropped was the copy of one.
    EXPECT_EQ(st.retransmitted, net.retransmissions());
    EXPECT_EQ(st.out_of_order, 0);
    EXPECT_LE(net.dropped_answers(), net.retransmissions());
    EXPECT_EQ(st.set_points_refused, 0);
    EXPECT_EQ(st.corrupt, 0);
  });
}

TEST(ServoBoard, ASecondControllerIsRefusedWhileTheSessionIsLive) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Served s(info);
  rt::NetDriver first(info, rt::default_dynamics(info), "127.0.0.1", s.board.port());
  first.start(robot->home());
  rt::NetDriver second(info, rt::default_dynamics(info), "127.0.0.1", s.board.port());
  try {
    second.start(robot->home());
    FAIL() << "expected a refusal";
  } catch (const rt::DriverFault& e) {
    EXPECT_EQ(e.kind, rt::DriverFault::Kind::Refused) << e.what();
    EXPECT_FALSE(e.controlled_stop_possible());
    EXPECT_NE(std::string(e.what()).find("another controller's session"), std::string::npos) << e.what();
  }
  // The first one's session goes on.
  rt::Command c{0, robot->home(), kin::Vec::Zero(10), kin::Vec::Zero(10), kin::Vec::Zero(10)};
  test::clocked_cycle(first, c, info);
  EXPECT_FALSE(first.fault()) << first.fault()->what();
  s.join();
  EXPECT_EQ(s.board.stats().refused, 1);
  EXPECT_EQ(s.board.requests(), 2);
}

TEST(ServoBoard, ASessionIdleBeyondTheTakeoverTimeCanBeTakenOver) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Served s(info, 0.2);
  rt::NetDriver first(info, rt::default_dynamics(info), "127.0.0.1", s.board.port());
  first.start(robot->home());
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));   // 5 × the takeover time
  rt::NetDriver second(info, rt::default_dynamics(info), "127.0.0.1", s.board.port());
  second.start(robot->home());
  rt::Command c{0, robot->home(), kin::Vec::Zero(10), kin::Vec::Zero(10), kin::Vec::Zero(10)};
  test::clocked_cycle(second, c, info);
  EXPECT_FALSE(second.fault());
  // The old controller is out of the session now: its requests are dropped, so it loses
  // the link rather than moving the arm.
  test::clocked_cycle(first, c, info);
  ASSERT_TRUE(first.fault());
  EXPECT_EQ(first.fault()->kind, rt::DriverFault::Kind::LinkLost) << first.fault()->what();
  s.join();
  const auto st = s.board.stats();
  EXPECT_EQ(st.sessions, 2);
  EXPECT_EQ(st.out_of_session, rt::NetDriver::kTransmissions);   // the old controller's tries within its cycle
}

TEST(ServoBoard, ARetransmissionGetsTheCachedAnswerWithoutAnotherCycle) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Served s(info);
  Udp ctl;
  const std::uint64_t nonce = 0x1234567890abcdefULL;
  auto q = counts_of(info, robot->home());
  ctl.send_to(s.board.port(), rt::wire::encode(request(nonce, 1, q, true)));
  ASSERT_TRUE(ctl.receive());
  q[2] += 100;   // q3 0.05 in: one cycle's worth of motion from rest, within amax
  const auto set_point = rt::wire::encode(request(nonce, 2, q));
  ctl.send_to(s.board.port(), set_point);
  const auto first = ctl.receive();
  ASSERT_TRUE(first);
  ctl.send_to(s.board.port(), set_point);   // the answer was "lost": the same request again
  const auto again = ctl.receive();
  ASSERT_TRUE(again);
  EXPECT_EQ(*again, *first);   // byte for byte
  // Not the next, not the last: a future seq and a replay of the start are dropped.
  ctl.send_to(s.board.port(), rt::wire::encode(request(nonce, 4, q)));
  ctl.send_to(s.board.port(), rt::wire::encode(request(nonce, 1, q, true)));
  ctl.send_to(s.board.port(), rt::wire::encode(request(nonce, 3, q)));
  const auto third = ctl.receive();
  ASSERT_TRUE(third);
  EXPECT_EQ(answer_of(*third).seq, 3u);
  s.join();
  const int per_cycle = info.timing.tick_ms / static_cast<int>(info.timing.servo_ms);
  EXPECT_EQ(s.board.servo().samples(), 2 * per_cycle);   // seq 2 and seq 3, each once
  const auto st = s.board.stats();
  EXPECT_EQ(st.executed, 3);
  EXPECT_EQ(st.retransmitted, 1);
  EXPECT_EQ(st.out_of_order, 2);
}

TEST(NetDriver, ALostAnswerIsRetriedAndTheBoardRunsTheCycleOnce) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const auto model = rt::default_dynamics(info);
  const CleanRun& clean = clean_run();
  // A proxy between the driver and the board that loses the board's answer to the motion's
  // 40th request once (counted from the motion: the ticks at rest before it depend on the
  // machine).
  linked([&] {
    Served s(info, rt::ServoBoard::kTakeoverSeconds, true, kNetScale);
    test::MotionStart motion;
    bool lost = false;
    test::Proxy proxy(s.board.port(), [&](test::Proxy::Dir d, long, const std::vector<unsigned char>& b) {
      test::Proxy::Action a;
      if (d == test::Proxy::Dir::Request) motion.request(b);
      else if (!lost && motion.answer(b) == 39) lost = a.drop = true;
      return a;
    });
    Outcome retried;
    long retransmissions = 0;
    {
      rt::NetDriver net(info, model, "127.0.0.1", proxy.port(), 1000, kNetScale);
      retried = run(*robot, net, model);
      retransmissions = net.retransmissions();
    }
    s.join();
    EXPECT_TRUE(lost);
    // At least that one (on a busy machine an answer may also come after a quarter of a
    // cycle and the request go out again); each answered from the cache, without a cycle.
    EXPECT_GE(retransmissions, 1);
    EXPECT_EQ(s.board.stats().retransmitted, retransmissions);
    EXPECT_EQ(extra_samples(s.board.servo().samples(), retried, info), extra_samples(clean.samples, clean.outcome, info));
    expect_same_motion(info, retried, clean.outcome);
  });
}

TEST(ServoBoard, ATripHoldsTheOutputsOffAndIgnoresSetPointsUntilANewSession) {
  auto robot = kin::default_robot();
  // A board whose q3 may take any step its checks see (its limits raised a hundredfold),
  // so that a set point its servos cannot follow reaches them and trips them.
  kin::RobotInfo info = robot->info();
  info.actuators[2].vmax *= 100;
  info.actuators[2].amax *= 100;
  info.actuators[2].dmax *= 100;
  Served s(info, 0.2, true);
  Udp ctl;
  const std::uint64_t nonce = 42;
  const auto home = counts_of(info, robot->home());
  constexpr std::uint32_t out3 = 1u << 3;
  ctl.send_to(s.board.port(), rt::wire::encode(request(nonce, 1, home, true, out3)));
  auto a = answer_of(*ctl.receive());
  EXPECT_EQ(a.status, 0);
  EXPECT_EQ(a.outputs, out3);
  EXPECT_EQ(a.inputs, out3);   // the loopback plug
  // q3 asked to jump 2.5 in within one cycle: beyond its following-error limit, it trips.
  auto far = home;
  far[2] += 5000;
  ctl.send_to(s.board.port(), rt::wire::encode(request(nonce, 2, far, false, out3)));
  const auto tripped = answer_of(*ctl.receive());
  EXPECT_TRUE(tripped.status & rt::wire::kTripped);
  EXPECT_EQ(tripped.axis, 3);
  EXPECT_EQ(tripped.outputs, 0u);   // every output off
  EXPECT_EQ(tripped.inputs, 0u);
  // Set points, outputs and even a start of the same session are ignored now.
  std::uint32_t seq = 2;
  for (const auto& target : {home, far, home}) {
    ++seq;
    ctl.send_to(s.board.port(), rt::wire::encode(request(nonce, seq, target, seq == 4, out3)));
    const auto held = answer_of(*ctl.receive());
    EXPECT_TRUE(held.status & rt::wire::kTripped) << "seq " << seq;
    EXPECT_EQ(held.measured, tripped.measured) << "seq " << seq;   // the brakes hold the arm
    EXPECT_EQ(held.outputs, 0u);
  }
  // A new session (after the takeover time) re-seats the servos and clears the trip.
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  ctl.send_to(s.board.port(), rt::wire::encode(request(43, 1, home, true, out3)));
  a = answer_of(*ctl.receive());
  EXPECT_EQ(a.status, 0);
  EXPECT_EQ(a.measured, home);
  EXPECT_EQ(a.outputs, out3);
  // A step of 600 counts (0.3 in): the emulated plant has true Coulomb and static friction,
  // here 5 % of a force limit that this board's hundredfold acceleration limit raised
  // hundredfold, so a step has to be one the servo breaks away on within one cycle.
  auto near = home;
  near[2] += 600;
  auto follow = request(43, 2, near, false, out3);
  const auto& q3 = s.board.servo().model()[2];
  follow.feedforward[2] = rt::to_dac(q3.gravity, q3.force_limit);   // it holds q3 against gravity, as a controller does
  ctl.send_to(s.board.port(), rt::wire::encode(follow));
  a = answer_of(*ctl.receive());
  EXPECT_EQ(a.status, 0);
  EXPECT_GT(a.measured[2], home[2]);   // following again
  s.join();
  const int per_cycle = info.timing.tick_ms / static_cast<int>(info.timing.servo_ms);
  // The cycle that tripped and the one after the new start: none for the ignored requests.
  EXPECT_EQ(s.board.servo().samples(), 2 * per_cycle);
}

// ---- a fake board: the controller checks what comes back ----

namespace {

/// A board the test scripts: it answers each request of the session with what `script`
/// makes of it (by default: measured = target, a perfect board).
class FakeBoard {
 public:
  using Script = std::function<void(const rt::wire::Request&, rt::wire::Answer&, long index)>;
  explicit FakeBoard(Script script) : script_(std::move(script)), thread_([this] { loop(); }) {}
  ~FakeBoard() {
    done_ = true;
    thread_.join();
  }
  int port() const { return udp_.port(); }
  bool altered() const { return altered_; }   // the script made an answer other than the honest one

 private:
  void loop() {
    test::realtime_priority();   // it stands for a board: it keeps up with the clock
    long index = 0;
    while (!done_) {
      int from = 0;
      auto got = udp_.receive(20, &from);
      if (!got) continue;
      rt::wire::Request r;
      if (rt::wire::decode(got->data(), got->size(), r) != rt::wire::Decoded::Ok) continue;
      if (r.flags & rt::wire::kEnd) continue;   // the controller is done
      if (r.seq == last_seq_ && !last_.empty()) {   // a repeat: the same answer again, as a board does
        udp_.send_to(from, last_);
        continue;
      }
      rt::wire::Answer a;
      a.nonce = r.nonce;
      a.seq = r.seq;
      a.outputs = r.outputs;
      a.period_us = r.period_us;
      a.measured = r.target;
      a.carriage = r.carriage;   // the carriage too, where it is sent
      a.carriage_measured = r.carriage_target;
      bool send = true;
      const rt::wire::Answer honest = a;
      script_(r, a, index++);
      if (a.seq != honest.seq || a.measured != honest.measured || a.status != honest.status) altered_ = true;
      last_seq_ = r.seq;
      last_.clear();
      if (a.seq == 0) send = false;   // the script's way to stay silent
      if (send) {
        last_ = rt::wire::encode(a);
        udp_.send_to(from, last_);
      }
    }
  }
  Udp udp_;
  Script script_;
  std::uint32_t last_seq_ = 0;
  std::vector<unsigned char> last_;
  std::atomic<bool> done_{false}, altered_{false};
  std::thread thread_;
};

/// Listing 1 through a fake board; the fault it stops with (none: nullopt). `ticks`: those of
/// the motion (segment != 0, from the first that leaves the seated position; the clock runs from the start, so how many ticks at rest come
/// before it and after it depends on the machine). A link the machine's load lost
/// (test::lost_link) is run again, up to test::kLinkAttempts times in all, unless `lost`: a
/// test of a lost link runs again only a run whose link was lost before the script changed
/// an answer.
std::optional<rt::DriverFault> run_once(const FakeBoard::Script& script, long* ticks, bool* faulted, int timeout_ms,
                                        bool* altered);
std::optional<rt::DriverFault> run_against(const FakeBoard::Script& script, long* ticks = nullptr, bool* faulted = nullptr,
                                           int timeout_ms = 2000, bool lost = false) {
  for (int attempt = 1;; ++attempt) {
    bool altered = false;
    auto f = run_once(script, ticks, faulted, timeout_ms, &altered);
    if (!f || !test::lost_link(*f) || (lost && altered) || attempt == test::kLinkAttempts) return f;
    EXPECT_FALSE(f->controlled_stop_possible()) << f->what();
  }
}
std::optional<rt::DriverFault> run_once(const FakeBoard::Script& script, long* ticks, bool* faulted, int timeout_ms,
                                        bool* altered) {
  auto robot = kin::default_robot();
  FakeBoard fake(script);
  rt::NetDriver net(robot->info(), rt::default_dynamics(robot->info()), "127.0.0.1", fake.port(), timeout_ms,
                    kNetScale);
  rt::Controller::Options opt;
  opt.realtime = true;
  opt.time_scale = kNetScale;
  net.start(robot->home());   // before the clock, as upsrun does
  rt::Controller ctl(*robot, net, opt);
  long n = 0;
  std::optional<kin::Vec> seated;
  bool moving = false;
  ctl.on_tick([&](const rt::Command& c, const kin::Vec&) {
    if (!seated) seated = c.q;
    moving = moving || (c.segment != 0 && c.q != *seated);
    n += moving && c.segment != 0;
  });
  std::optional<rt::DriverFault> fault;
  test::on_planning_thread([&] {
    try {
      for (const auto& c : test::listing1_commands(robot->info(), {true})) ctl.submit(c);
      ctl.sync();
    } catch (const rt::Stopped& e) {   // a fault stops the arm; the report carries it, typed
      fault = e.report.fault;
      EXPECT_TRUE(fault) << e.what();
    }
  });
  if (ticks) *ticks = n;
  if (faulted) *faulted = fault.has_value();
  *altered = fake.altered();
  return fault;
}

bool has(const rt::DriverFault& f, const std::string& text) { return std::string(f.what()).find(text) != std::string::npos; }

}  // namespace

TEST(NetDriver, APerfectFakeBoardRunsTheListingToTheEnd) {
  long ticks = 0;
  EXPECT_FALSE(run_against([](const rt::wire::Request&, rt::wire::Answer&, long) {}, &ticks));
  // The motion's: Listing 1 with continuous path plans 245 ticks, the first at the seated
  // position; the 244 that leave it, all of them.
  EXPECT_EQ(ticks, 244);
}

TEST(NetDriver, AFrozenEncoderStopsTheRunWithAFollowingError) {
  // From the answer to the motion's 20th request on (whatever the ticks at rest before it),
  // every axis reads what it read then.
  std::vector<std::int32_t> frozen;
  bool faulted = false;
  long ticks = 0;
  test::MotionStart motion;
  auto f = run_against(
      [&](const rt::wire::Request& r, rt::wire::Answer& a, long) {
        const long i = motion.request(r);
        if (i == 20) frozen = a.measured;
        if (i >= 20) a.measured = frozen;
      },
      &ticks, &faulted);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError) << f->what();
  EXPECT_EQ(f->axis, 2) << f->what();
  EXPECT_TRUE(f->controlled_stop_possible());
  EXPECT_TRUE(faulted);
  EXPECT_LT(ticks, 200);
  EXPECT_TRUE(has(*f, "actuator 3 (q3)") && has(*f, "at tick " + std::to_string(f->tick)) && has(*f, " counts (") &&
              has(*f, " in)") && has(*f, "the limit is 1000 counts (0.5000 in)"))
      << f->what();
}

TEST(NetDriver, AnOffsetOf5000CountsIsAnImplausibleJump) {
  auto f = run_against([&](const rt::wire::Request&, rt::wire::Answer& a, long i) {
    if (i >= 10) a.measured[2] += 5000;
  });
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::Implausible) << f->what();
  EXPECT_EQ(f->axis, 2);
  EXPECT_EQ(f->tick, 9);   // answer 10 counting from 0: after the start's and those of ticks 0..8
  EXPECT_TRUE(f->controlled_stop_possible());
  EXPECT_TRUE(has(*f, "actuator 3 (q3)") && has(*f, "a move of ") && has(*f, " in)") && has(*f, "at tick 9")) << f->what();
}

TEST(NetDriver, AnOffsetOf5000CountsFromTheStartIsAFollowingError) {
  auto f = run_against([&](const rt::wire::Request&, rt::wire::Answer& a, long) { a.measured[2] += 5000; });
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError) << f->what();
  EXPECT_EQ(f->axis, 2);
  EXPECT_EQ(f->tick, 0);
  EXPECT_TRUE(has(*f, "off by 5000 counts (2.5000 in)")) << f->what();
}

TEST(NetDriver, AnOverflowedEncoderIsImplausible) {
  for (std::int32_t bad : {std::numeric_limits<std::int32_t>::max(), std::numeric_limits<std::int32_t>::min()}) {
    auto f = run_against([&](const rt::wire::Request&, rt::wire::Answer& a, long i) {
      if (i == 5) a.measured[0] = bad;
    });
    ASSERT_TRUE(f);
    EXPECT_EQ(f->kind, rt::DriverFault::Kind::Implausible) << f->what();
    EXPECT_EQ(f->axis, 0);
    EXPECT_TRUE(has(*f, "actuator 1 (q1) measured " + std::to_string(bad) + " counts (") &&
                has(*f, "overflow or sentinel") && has(*f, "at tick 4"))
        << f->what();
  }
}

TEST(NetDriver, ABoardThatReportsATripStopsTheRunWithNoControlledStop) {
  auto f = run_against([&](const rt::wire::Request&, rt::wire::Answer& a, long i) {
    if (i >= 30) {
      a.status = rt::wire::kTripped;
      a.axis = 3;
      a.outputs = 0;
    }
  });
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::BoardTripped) << f->what();
  EXPECT_EQ(f->axis, 2);
  EXPECT_FALSE(f->controlled_stop_possible());
  EXPECT_TRUE(has(*f, "reports a servo trip at tick 29: actuator 3 (q3) measured")) << f->what();
}

TEST(NetDriver, AnswersOutsideTheSessionOrLateAreDroppedNotBelieved) {
  // Before each true answer the fake board sends one with another nonce and one with an
  // older seq, both with a position far off: the driver must take neither.
  auto robot = kin::default_robot();
  Udp udp;
  std::atomic<bool> done{false};
  std::atomic<long> answered{0};
  std::thread board([&] {
    test::realtime_priority();
    while (!done) {
      int from = 0;
      auto got = udp.receive(20, &from);
      if (!got) continue;
      rt::wire::Request r;
      if (rt::wire::decode(got->data(), got->size(), r) != rt::wire::Decoded::Ok || (r.flags & rt::wire::kEnd)) continue;
      ++answered;
      rt::wire::Answer a;
      a.nonce = r.nonce;
      a.seq = r.seq;
      a.outputs = r.outputs;
      a.period_us = r.period_us;
      a.measured = r.target;
      a.carriage = r.carriage;
      a.carriage_measured = r.carriage_target;
      rt::wire::Answer wrong = a;
      for (auto& m : wrong.measured) m += 3000;
      wrong.nonce = r.nonce ^ 1;
      udp.send_to(from, rt::wire::encode(wrong));
      wrong.nonce = r.nonce;
      wrong.seq = r.seq - 1;
      udp.send_to(from, rt::wire::encode(wrong));
      udp.send_to(from, rt::wire::encode(a));
    }
  });
  long dropped = 0, retransmissions = 0, ticks = 0;
  struct Joined {   // the fake board's thread, whatever the run throws
    std::atomic<bool>& done;
    std::thread& t;
    ~Joined() {
      done = true;
      if (t.joinable()) t.join();
    }
  } joined{done, board};
  linked([&] {
    answered = 0;
    ticks = 0;
    rt::NetDriver net(robot->info(), {}, "127.0.0.1", udp.port(), 2000, kNetScale);
    rt::Controller::Options opt;
    opt.realtime = true;
    opt.time_scale = kNetScale;
    net.start(robot->home());   // before the clock, as upsrun does
    rt::Controller ctl(*robot, net, opt);
    double worst = 0;
    ctl.on_tick([&](const rt::Command& c, const kin::Vec& m) {
      ++ticks;
      worst = std::max(worst, (c.q - m).cwiseAbs().maxCoeff());
    });
    test::on_planning_thread([&] {
      for (const auto& c : test::listing1_commands(robot->info(), {true})) ctl.submit(c);
      ctl.sync();
    });
    EXPECT_LE(worst, 0.5 / 2000 + 1e-12);   // what was taken is the true answer, to the count
    dropped = net.dropped_answers();
    retransmissions = net.retransmissions();
  });
  done = true;
  board.join();
  // Two per request: the start and every tick (those at rest before and after the motion,
  // as many as the machine made, and the motion's 246), and a cycle the clock may have begun
  // as the run ended; each request sent again (on a busy machine an answer may come after a
  // quarter of a cycle) was answered three times more, none of which the driver took.
  EXPECT_GE(ticks, 246);
  EXPECT_GE(dropped, 2 * (ticks + 1));
  EXPECT_LE(dropped, 3 * answered - (ticks + 1));
  EXPECT_LE(answered, ticks + 2 + retransmissions);
}

TEST(NetDriver, ABoardThatFallsSilentIsALostLink) {
  long ticks = 0;
  auto f = run_against(
      [&](const rt::wire::Request&, rt::wire::Answer& a, long i) {
        if (i >= 7) a.seq = 0;   // silent
      },
      &ticks, nullptr, 300, true);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::LinkLost) << f->what();
  EXPECT_FALSE(f->controlled_stop_possible());
  EXPECT_TRUE(has(*f, "no answer from the board at 127.0.0.1:") && has(*f, "at tick 6")) << f->what();
}

TEST(NetDriver, AVersionOneBoardIsAClearProtocolError) {
  auto robot = kin::default_robot();
  Udp udp;
  std::thread board([&] {
    int from = 0;
    if (!udp.receive(10000, &from)) return;
    std::vector<unsigned char> v1 = {0x55, 0x50, 0x53, 0x61};   // "UPSa", then a version-1 answer
    v1.resize(16 + 4 * robot->info().actuators.size(), 0);
    udp.send_to(from, v1);
  });
  rt::NetDriver net(robot->info(), {}, "127.0.0.1", udp.port(), 2000);
  try {
    net.start(robot->home());
    FAIL() << "expected a protocol error";
  } catch (const rt::DriverFault& e) {
    EXPECT_EQ(e.kind, rt::DriverFault::Kind::Protocol) << e.what();
    EXPECT_NE(std::string(e.what()).find("speaks protocol version 1"), std::string::npos) << e.what();
  }
  board.join();
}

TEST(ServoBoard, AVersionOneControllerIsIgnoredAndCounted) {
  auto robot = kin::default_robot();
  rt::ServoBoard board(robot->info());
  std::vector<std::string> events;   // what upsboard prints on standard error
  board.on_event([&](const std::string& line) { events.push_back(line); });
  std::thread server([&] { board.serve(); });
  Udp old;
  old.send_to(board.port(), version1_start(10));
  // Any version but 4 in the new header: refused with the bad-version bit.
  rt::wire::Request r = request(9, 1, counts_of(robot->info(), robot->home()), true);
  r.version = 5;
  old.send_to(board.port(), rt::wire::encode(r));
  const auto a = old.receive();
  ASSERT_TRUE(a);
  rt::wire::Answer ans;
  ASSERT_EQ(rt::wire::decode(a->data(), a->size(), ans), rt::wire::Decoded::Ok);
  EXPECT_TRUE(ans.status & rt::wire::kBadVersion);
  board.stop();
  server.join();
  EXPECT_EQ(board.stats().other_version, 2);
  EXPECT_EQ(board.stats().sessions, 0);
  EXPECT_EQ(board.requests(), 0);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_NE(events[0].find("a protocol version 1 request from 127.0.0.1:" + std::to_string(old.port())),
            std::string::npos)
      << events[0];
  EXPECT_NE(events[0].find("update the controller"), std::string::npos) << events[0];
  EXPECT_NE(events[1].find("a protocol version 5 request"), std::string::npos) << events[1];
}

// ---- the wire format ----

TEST(Wire, RequestsAndAnswersRoundTrip) {
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 500; ++trial) {
    rt::wire::Request r;
    r.flags = static_cast<std::uint16_t>(rng());
    r.nonce = rng();
    r.seq = static_cast<std::uint32_t>(rng());
    r.outputs = static_cast<std::uint32_t>(rng());
    r.tick = static_cast<std::int64_t>(rng());
    const std::size_t n = rng() % 17;
    r.period_us = static_cast<std::uint32_t>(rng());
    for (std::size_t i = 0; i < n; ++i) {
      r.target.push_back(static_cast<std::int32_t>(rng()));
      r.velocity.push_back(static_cast<std::int32_t>(rng()));
      r.feedforward.push_back(static_cast<std::int16_t>(rng()));
    }
    const std::size_t m = rng() % 2;   // the carriage's block, or none
    r.carriage = m == 1;
    if (r.carriage) {
      r.carriage_target = static_cast<std::int32_t>(rng());
      r.carriage_velocity = static_cast<std::int32_t>(rng());
      r.carriage_feedforward = static_cast<std::int16_t>(rng());
    }
    const auto bytes = rt::wire::encode(r);
    ASSERT_EQ(bytes.size(), rt::wire::request_size(n, m));
    rt::wire::Request back;
    ASSERT_EQ(rt::wire::decode(bytes.data(), bytes.size(), back), rt::wire::Decoded::Ok);
    EXPECT_EQ(back.flags, r.flags);
    EXPECT_EQ(back.nonce, r.nonce);
    EXPECT_EQ(back.seq, r.seq);
    EXPECT_EQ(back.outputs, r.outputs);
    EXPECT_EQ(back.tick, r.tick);
    EXPECT_EQ(back.period_us, r.period_us);
    EXPECT_EQ(back.target, r.target);
    EXPECT_EQ(back.velocity, r.velocity);
    EXPECT_EQ(back.feedforward, r.feedforward);
    EXPECT_EQ(back.carriage, r.carriage);
    EXPECT_EQ(back.carriage_target, r.carriage_target);
    EXPECT_EQ(back.carriage_velocity, r.carriage_velocity);
    EXPECT_EQ(back.carriage_feedforward, r.carriage_feedforward);

    rt::wire::Answer a;
    a.status = static_cast<std::uint16_t>(rng());
    a.nonce = rng();
    a.seq = static_cast<std::uint32_t>(rng());
    a.inputs = static_cast<std::uint32_t>(rng());
    a.outputs = static_cast<std::uint32_t>(rng());
    a.axis = static_cast<std::uint16_t>(rng());
    a.reason = static_cast<rt::wire::Reason>(rng() % 10);
    a.period_us = static_cast<std::uint32_t>(rng());
    for (std::size_t i = 0; i < n; ++i) a.measured.push_back(static_cast<std::int32_t>(rng()));
    a.carriage = m == 1;
    if (a.carriage) a.carriage_measured = static_cast<std::int32_t>(rng());
    const auto abytes = rt::wire::encode(a);
    ASSERT_EQ(abytes.size(), rt::wire::answer_size(n, m));
    rt::wire::Answer aback;
    ASSERT_EQ(rt::wire::decode(abytes.data(), abytes.size(), aback), rt::wire::Decoded::Ok);
    EXPECT_EQ(aback.status, a.status);
    EXPECT_EQ(aback.nonce, a.nonce);
    EXPECT_EQ(aback.seq, a.seq);
    EXPECT_EQ(aback.inputs, a.inputs);
    EXPECT_EQ(aback.outputs, a.outputs);
    EXPECT_EQ(aback.axis, a.axis);
    EXPECT_EQ(aback.reason, a.reason);
    EXPECT_EQ(aback.period_us, a.period_us);
    EXPECT_EQ(aback.measured, a.measured);
    EXPECT_EQ(aback.carriage, a.carriage);
    EXPECT_EQ(aback.carriage_measured, a.carriage_measured);
  }
}

TEST(Wire, IsLittleEndianWithTheMagicAndVersionFirst) {
  rt::wire::Request r;
  r.nonce = 0x0102030405060708ULL;
  const auto b = rt::wire::encode(r);
  const std::vector<unsigned char> head(b.begin(), b.begin() + 16);
  EXPECT_EQ(head, (std::vector<unsigned char>{'U', 'P', 'S', 'R', 4, 0, 0, 0, 8, 7, 6, 5, 4, 3, 2, 1}));
  rt::wire::Answer a;
  const auto ab = rt::wire::encode(a);
  EXPECT_EQ(std::vector<unsigned char>(ab.begin(), ab.begin() + 6), (std::vector<unsigned char>{'U', 'P', 'S', 'A', 4, 0}));
  // The last four bytes: the CRC-32C of all before, little-endian.
  const std::uint32_t crc = rt::wire::crc32c(b.data(), b.size() - 4);
  EXPECT_EQ(std::vector<unsigned char>(b.end() - 4, b.end()),
            (std::vector<unsigned char>{static_cast<unsigned char>(crc), static_cast<unsigned char>(crc >> 8),
                                        static_cast<unsigned char>(crc >> 16), static_cast<unsigned char>(crc >> 24)}));
}

TEST(Wire, AnythingButAWholeDatagramOfThisVersionIsRefused) {
  rt::wire::Request r = request(5, 6, {1, 2, 3}, true);
  const auto b = rt::wire::encode(r);
  // Every truncation and every extension by a byte.
  for (std::size_t len = 0; len < b.size(); ++len) {
    rt::wire::Request out;
    const auto d = rt::wire::decode(b.data(), len, out);
    EXPECT_TRUE(d == rt::wire::Decoded::NotOurs || d == rt::wire::Decoded::Malformed || d == rt::wire::Decoded::Corrupt)
        << len;
  }
  auto longer = b;
  longer.push_back(0);
  rt::wire::Request out;
  EXPECT_EQ(rt::wire::decode(longer.data(), longer.size(), out), rt::wire::Decoded::Corrupt);
  // An answer is not a request, nor the reverse.
  rt::wire::Answer a;
  EXPECT_EQ(rt::wire::decode(b.data(), b.size(), a), rt::wire::Decoded::NotOurs);
  // Version 1 and other versions are told apart, never parsed as this one.
  const auto v1 = version1_start(3);
  EXPECT_EQ(rt::wire::decode(v1.data(), v1.size(), out), rt::wire::Decoded::Version1);
  r.version = 7;
  const auto v7 = rt::wire::encode(r);
  EXPECT_EQ(rt::wire::decode(v7.data(), v7.size(), out), rt::wire::Decoded::OtherVersion);
  EXPECT_EQ(out.version, 7);
  // Random bytes never crash the decoder, and are almost never a request.
  std::mt19937 rng(3);
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<unsigned char> junk(rng() % 80);
    for (auto& c : junk) c = static_cast<unsigned char>(rng());
    rt::wire::Request j;
    EXPECT_NE(rt::wire::decode(junk.data(), junk.size(), j), rt::wire::Decoded::Ok);
  }
}

// ---- plausibility ----

TEST(PlausibilityCheck, OverflowTravelAndJumpLimits) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  rt::PlausibilityCheck check(info);
  const auto home = counts_of(info, robot->home());
  EXPECT_FALSE(check.check(0, home));
  // q3: 2000 counts/in, vmax 57.3 in/s, T_t 32 ms: at most 1.25 × 57.3 × 0.032 × 2000 + 2
  // = 4586 counts in one cycle.
  auto next = home;
  next[2] += 4585;
  EXPECT_FALSE(check.check(1, next)) << "a move the axis can make";
  next[2] += 4587;
  auto f = check.check(2, next);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::Implausible);
  EXPECT_EQ(f->axis, 2);
  EXPECT_EQ(f->tick, 2);
  // After a reset (a start), no previous reading to jump from.
  check.reset();
  EXPECT_FALSE(check.check(3, next));
  // Travel: q1 from -5 to 90 in, following error 0.5 in: 181000 counts is the edge.
  auto edge = next;
  check.reset();
  edge[0] = 181000;
  EXPECT_FALSE(check.check(4, edge));
  check.reset();
  edge[0] = 181001;
  f = check.check(5, edge);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->axis, 0);
  EXPECT_NE(std::string(f->what()).find("beyond its travel -10000 counts (-5.0000 in) to 180000 counts (90.0000 in)"),
            std::string::npos)
      << f->what();
  // A rotary axis in degrees: q7 has 100 counts/deg, vmax 45 deg/s: 182 counts a cycle.
  check.reset();
  auto r = home;
  EXPECT_FALSE(check.check(6, r));
  r[6] += 181;
  EXPECT_FALSE(check.check(7, r));
  r[6] += 183;
  f = check.check(7, r);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->axis, 6);
  EXPECT_NE(std::string(f->what()).find(" deg)"), std::string::npos) << f->what();
  // The wrong number of axes.
  EXPECT_TRUE(check.check(8, {1, 2, 3}));
}

TEST(ServoBoard, AControllerThatEndsItsSessionLetsTheNextOneStartAtOnce) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  Served s(info);   // the takeover time is 2 s: far longer than this test waits
  {
    rt::NetDriver first(info, rt::default_dynamics(info), "127.0.0.1", s.board.port());
    first.start(robot->home());
  }   // its destructor ends the session
  rt::NetDriver second(info, rt::default_dynamics(info), "127.0.0.1", s.board.port());
  EXPECT_NO_THROW(second.start(robot->home()));
  s.join();
  const auto st = s.board.stats();
  EXPECT_EQ(st.sessions, 2);
  EXPECT_EQ(st.ended, 1);
  EXPECT_EQ(st.refused, 0);
  EXPECT_EQ(st.executed, 2);
}
