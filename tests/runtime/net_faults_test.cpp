// A wire that cannot lie unnoticed: the controller on the clock, an emulated board, and the
// test suite's fault-injecting proxy between them (tests/drivers/net_helpers.hpp) flipping
// bits in requests and answers, dropping, duplicating, reordering, delaying and replaying
// datagrams, each deterministic from its seed.
//
// The property, for every fault: either the run completes and the arm did exactly what it
// does on a clean link (the board's servos followed the same targets, the controller read
// the same positions), or it ends in a typed driver fault, the board's servos having followed
// nothing but a prefix of the plan's targets and then, where they moved, a stop of the
// board's own within each axis's deceleration. A datagram that fails its CRC-32C is dropped
// like a lost one and recovered by retransmission within the cycle; a duplicate or a replay
// is ignored; a peer that lies with a valid CRC is refused by the checks on the other side.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "../drivers/net_helpers.hpp"
#include "listing1.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;
using test::kNetScale;
using test::Proxy;

namespace {

/// The datagrams of the start and the first set points go through untouched: the controller
/// starts the board on its clock thread at the first tick, which can make that tick's cycle
/// short in wall time (the clock catches up), too short for a retransmission.
constexpr long kFirstFaulty = 4;

/// What one run did.
struct Outcome {
  std::vector<kin::Vec> measured;                 // per tick from the motion's first (the first set point off the seat), as read
  long lead = 0;                                  // ticks at rest before it (the clock runs from the start: the machine's)
  std::vector<std::vector<std::int32_t>> followed;   // the targets of the board's cycles for the controller, from the
                                                     // first that leaves the seated position
  std::vector<std::vector<std::int32_t>> own;        // the targets of the board's own cycles
  std::optional<rt::DriverFault> fault;
  bool controlled = true;
  rt::ServoBoard::Stats stats;
  long retransmissions = 0, corrupt_answers = 0;
  long squeezed = 0;   // cycles the clock squeezed catching up (their answer read a cycle late)
};

/// A short motion on the clock: q3 out and back in, q9 standing (3 s of robot time, 0.4 s of
/// wall time at kNetScale), through a proxy with `fate` (none: no proxy at all).
Outcome run(std::optional<Proxy::Fate> fate) {
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const auto model = rt::default_dynamics(info);
  Outcome out;
  {
    test::Recorded rec(info, kNetScale, rt::ServoBoard::kWatchdogPeriods);
    std::unique_ptr<Proxy> proxy;
    if (fate) proxy = std::make_unique<Proxy>(rec.board.port(), *fate);
    {
      rt::NetDriver net(info, model, "127.0.0.1", proxy ? proxy->port() : rec.board.port(), 200, kNetScale);
      net.start(robot->home());   // before the clock, as upsrun does: the controller's own start changes nothing then
      rt::Controller::Options opt;
      opt.dynamics = model;
      opt.realtime = true;
      opt.time_scale = kNetScale;
      // What the clock thread's on_tick writes outlives the controller (its clock runs until
      // the controller is gone).
      bool moving = false;
      std::optional<kin::Vec> seated;
      rt::Controller ctl(*robot, net, opt);
      ctl.on_tick([&](const rt::Command& c, const kin::Vec& m) {
        if (!seated) seated = c.q;
        if (!moving && (c.segment == 0 || c.q == *seated)) {   // (the first segment's tick 0 is at the seat)
          ++out.lead;
          return;
        }
        moving = true;
        out.measured.push_back(m);
      });
      plan::Modal m = plan::Modal::defaults(info);
      m.acceleration = 0.5;
      m.speed = 0.5;
      test::on_planning_thread([&] {
        try {
          ctl.submit(test::single(kin::Space::Actuator, 2, 30.0, m, 1));
          ctl.submit(test::single(kin::Space::Actuator, 2, 10.0, m, 2));
          ctl.sync();
        } catch (const rt::Stopped& e) {
          out.fault = e.report.fault;
          out.controlled = e.report.controlled;
          EXPECT_TRUE(out.fault) << e.what();
        }
      });
      out.retransmissions = net.retransmissions();
      out.corrupt_answers = net.corrupt_answers();
      out.squeezed = net.squeezed_cycles();
    }
    // The board's own stop, if it makes one, ends with its axes at rest.
    if (out.fault) rec.wait_for("at rest");
    rec.join();
    out.stats = rec.board.stats();
    for (std::size_t k = 0; k < rec.samples.size(); k += 32)
      (rec.samples[k].own ? out.own : out.followed).push_back(rec.samples[k].target);
    out.followed = test::from_motion(out.followed);
  }
  return out;
}

void expect_no_lie(const Outcome& r, const std::string& what);

/// run(make()) until a run's link holds (test::lost_link: the machine's load, not the fault
/// under test), each lost run checked to be safe; `make` gives a fresh fate (and resets what
/// the test counts). A fate that loses the link itself is run once, with run().
/// With `injected`: only a link lost before the fault under test was injected is run again.
Outcome run_linked(const std::function<std::optional<Proxy::Fate>()>& make, const std::string& what,
                   const std::function<bool()>& injected = {}) {
  for (int attempt = 1;; ++attempt) {
    Outcome r = run(make());
    if (!r.fault || !test::lost_link(*r.fault) || (injected && injected()) || attempt == test::kLinkAttempts) return r;
    EXPECT_FALSE(r.controlled) << what << ": " << r.fault->what();
    if (what != "clean") expect_no_lie(r, what + " (a lost link under the machine's load, attempt " + std::to_string(attempt) + ")");
  }
}

const Outcome& clean() {
  static const Outcome r = run_linked([] { return std::nullopt; }, "clean");
  return r;
}

/// The property of every run: the clean run's motion; or a typed fault, after which the
/// arm may leave the plan only to stop — under the controller's control (each step changing
/// by at most the axis's acceleration limit) or the board's own (at most its dmax).
void expect_no_lie(const Outcome& r, const std::string& what) {
  const Outcome& c = clean();
  ASSERT_FALSE(c.fault) << c.fault->what();
  auto robot = kin::default_robot();
  const auto& info = robot->info();
  const double T = info.timing.tick_ms / 1000.0;
  std::size_t same = 0;   // cycles the board followed as on the clean link
  while (same < r.followed.size() && same < c.followed.size() && r.followed[same] == c.followed[same]) ++same;
  if (!r.fault) {
    // All of it, and at most a cycle or two more at rest at the end (the clock stops at the
    // first tick that sees the arm settled).
    // (The clean run's cycles at rest after its plan's end, as many as its machine made, count
    // as one.)
    std::size_t motion = c.followed.size();
    while (motion > 1 && c.followed[motion - 2] == c.followed.back()) --motion;
    ASSERT_GE(same + 2, motion) << what << ": the board left the plan at cycle " << same << " without a fault";
    for (std::size_t k = same; k < r.followed.size(); ++k) ASSERT_EQ(r.followed[k], c.followed.back()) << what;
    const std::size_t ticks = std::min(r.measured.size(), c.measured.size());
    for (std::size_t k = 0; k < ticks; ++k)
      ASSERT_LE(test::apart_reading(info, r.measured, c.measured, k, r.squeezed + c.squeezed > 0), test::kSettlingCounts + 1e-6)
          << what << ": tick " << k << " of the motion (" << r.measured[k].transpose() << " against "
          << c.measured[k].transpose() << "; before " << r.measured[k > 0 ? k - 1 : 0].transpose() << " against "
          << c.measured[k > 0 ? k - 1 : 0].transpose() << "; squeezed cycles " << r.squeezed << ", " << c.squeezed
          << "; leads " << r.lead << ", " << c.lead << ")";
    EXPECT_TRUE(r.own.empty()) << what;
    return;
  }
  // From the last two cycles of the plan on: the controller's stop, then the board's own.
  std::vector<std::vector<std::int32_t>> t;
  std::vector<bool> mine;
  for (std::size_t k = same >= 2 ? same - 2 : 0; k < r.followed.size(); ++k) {
    t.push_back(r.followed[k]);
    mine.push_back(false);
  }
  for (const auto& o : r.own) {
    t.push_back(o);
    mine.push_back(true);
  }
  bool first_own = true;
  for (std::size_t j = 2; j < t.size(); ++j) {
    for (std::size_t i = 0; i < info.actuators.size(); ++i) {
      const auto& a = info.actuators[i];
      const double c2 = T * T * rt::counts_per_internal(a);
      const double d2 = std::abs(static_cast<double>(t[j][i]) - 2.0 * t[j - 1][i] + t[j - 2][i]);
      // The board's first own step continues from the commanded velocity, which consecutive
      // targets only approximate (by up to amax·T/2 either way).
      const double bound = mine[j] ? a.dmax * c2 + (first_own ? std::max(a.amax, a.dmax) * c2 : 0.0)
                                   : std::max(a.amax, a.dmax) * c2;
      ASSERT_LE(d2, bound + 2) << what << ": cycle " << j << " of the stop (" << (mine[j] ? "the board's" : "the controller's")
                               << "), actuator " << i + 1;
    }
    if (mine[j]) first_own = false;
  }
}


}  // namespace

TEST(WireFaults, TheCleanRunCompletes) {
  const Outcome& c = clean();
  ASSERT_FALSE(c.fault) << c.fault->what();
  EXPECT_GT(c.followed.size(), 60u);
  EXPECT_EQ(c.stats.corrupt, 0);
  EXPECT_EQ(c.stats.set_points_refused, 0);
  EXPECT_EQ(c.stats.watchdog_stops, 0);
}

TEST(WireFaults, FlippedBitsInRequestsAreDroppedAndRecovered) {
  // Every 7th request datagram gets one bit flipped (a different bit each time, header,
  // targets, velocities, feedforward and CRC alike): the board drops it, the driver sends it
  // again a quarter of a cycle later, and nothing of the motion changes.
  long flipped = 0;
  const Outcome r = run_linked([&] {
    flipped = 0;
    return Proxy::Fate([&](Proxy::Dir d, long i, const std::vector<unsigned char>& b) {
      Proxy::Action a;
      if (d == Proxy::Dir::Request && i % 7 == 3) {
        a.flip_bits = {static_cast<int>((i * 37) % (b.size() * 8))};
        ++flipped;
      }
      return a;
    });
  }, "request bit flips");
  expect_no_lie(r, "request bit flips");
  EXPECT_FALSE(r.fault) << r.fault->what();
  EXPECT_GT(flipped, 5);
  // Each flipped one reached the board and was dropped (but perhaps the session's end, after
  // which the board stopped listening), and went again.
  // (A flip in the magic makes it not the protocol's at all: malformed rather than corrupt.)
  EXPECT_LE(r.stats.corrupt + r.stats.malformed, flipped);
  EXPECT_GE(r.stats.corrupt + r.stats.malformed, flipped - 1);
  EXPECT_GE(r.retransmissions, flipped - 1);
}

TEST(WireFaults, FlippedBitsInAnswersAreDroppedAndRecovered) {
  long flipped = 0;
  const Outcome r = run_linked([&] {
    flipped = 0;
    return Proxy::Fate([&](Proxy::Dir d, long i, const std::vector<unsigned char>& b) {
      Proxy::Action a;
      if (d == Proxy::Dir::Answer && i % 5 == 2) {
        a.flip_bits = {static_cast<int>((i * 53) % (b.size() * 8))};
        ++flipped;
      }
      return a;
    });
  }, "answer bit flips");
  expect_no_lie(r, "answer bit flips");
  EXPECT_FALSE(r.fault) << r.fault->what();
  EXPECT_GT(flipped, 10);
  // Each dropped (but for copies that came after the driver's last cycle), and the request
  // answered again from the board's cache.
  EXPECT_LE(r.corrupt_answers, flipped);
  EXPECT_GE(r.corrupt_answers, flipped - 3);
  EXPECT_GE(r.stats.retransmitted, r.corrupt_answers);
}

TEST(WireFaults, DroppedDuplicatedReorderedAndReplayedDatagramsChangeNothing) {
  const Outcome r = run_linked([] { return Proxy::Fate([](Proxy::Dir d, long i, const std::vector<unsigned char>&) {
    Proxy::Action a;
    const bool req = d == Proxy::Dir::Request;
    if (i < kFirstFaulty) return a;
    switch (i % 11) {
      case 1: a.drop = true; break;                    // lost
      case 3: a.duplicate = true; break;               // twice
      case 5: a.hold = !req; break;                    // an answer held back behind the next
      case 7: a.replay = req ? 4 : 3; break;           // an old one sent again
      case 9: a.delay_ms = 0; a.duplicate = req; break;
      default: break;
    }
    return a;
  }); }, "drops, duplicates, reordering, replays");
  expect_no_lie(r, "drops, duplicates, reordering, replays");
  EXPECT_FALSE(r.fault) << r.fault->what();
  EXPECT_GT(r.stats.out_of_order, 5);   // the replayed requests: never executed
  EXPECT_GT(r.stats.retransmitted, 5);  // the duplicates and the lost answers' repeats: from the cache
}

TEST(WireFaults, AnAnswerLateBeyondItsCycleIsALostLinkAndTheBoardStopsTheArm) {
  // The answers of one cycle (the first and every repeat) held 40 ms, ten periods: the
  // controller's cycle ends without one (a lost link: it sends nothing more), and the
  // board's watchdog brings the moving q3 to rest itself.
  // (The 30th of the motion's: the ticks at rest before it depend on the machine.)
  // A link the machine's load lost before that is a run again.
  long first = -1;
  test::MotionStart motion;
  const Outcome r = run_linked([&] {
    first = -1;
    motion = {};
    return Proxy::Fate([&](Proxy::Dir d, long, const std::vector<unsigned char>& b) {
      Proxy::Action a;
      if (d != Proxy::Dir::Answer) {
        motion.request(b);
        return a;
      }
      const auto ans = test::answer_of(b);
      if (first < 0 && motion.answer(b) == 30) first = ans.seq;
      if (first >= 0 && ans.seq == static_cast<std::uint32_t>(first)) a.delay_ms = 40;
      return a;
    });
  }, "a late answer", [&] { return first >= 0; });
  ASSERT_GE(first, 0) << "the answer to hold never came";
  expect_no_lie(r, "a late answer");
  ASSERT_TRUE(r.fault);
  EXPECT_EQ(r.fault->kind, rt::DriverFault::Kind::LinkLost) << r.fault->what();
  EXPECT_FALSE(r.controlled);
  // q3 was moving: the board's own stop ran (its watchdog's, or the one it makes when the
  // controller ends the session while the axes move, whichever came first).
  EXPECT_FALSE(r.own.empty());
}

TEST(WireFaults, ALyingControllerIsRefusedByTheBoard) {
  // A bit flipped in q9's target before the CRC was made (a valid CRC: no wire error, a
  // controller that lies): q9, never commanded, would jump 0.256 in; the board refuses it,
  // brings the arm to rest itself, and the controller reports the typed fault.
  auto robot = kin::default_robot();
  const std::size_t q9 = rt::wire::kRequestHeader + 10 * 8;   // the 9th axis's target
  // (The motion's 25th request, once: the ticks at rest before it depend on the machine.)
  test::MotionStart motion;
  bool lied = false;
  const Outcome r = run_linked([&] {
    motion = {};
    lied = false;
    return Proxy::Fate([&](Proxy::Dir d, long, const std::vector<unsigned char>& b) {
      Proxy::Action a;
      if (d == Proxy::Dir::Request && motion.request(b) == 25 && !lied) {
        lied = true;
        a.flip_bits = {static_cast<int>(q9 * 8 + 9)};
        a.recompute_crc = true;
      }
      return a;
    });
  }, "a lying controller");
  expect_no_lie(r, "a lying controller");
  ASSERT_TRUE(r.fault);
  EXPECT_EQ(r.fault->kind, rt::DriverFault::Kind::SetPointRefused) << r.fault->what();
  EXPECT_TRUE(r.fault->board_stops());
  EXPECT_EQ(r.fault->axis, 8);
  EXPECT_EQ(r.stats.set_points_refused, 1);
  const auto home9 = rt::to_counts(robot->info().actuators[8], robot->home()[8]);
  for (const auto& t : r.followed) EXPECT_EQ(t[8], home9);
  for (const auto& t : r.own) EXPECT_EQ(t[8], home9);
}

TEST(WireFaults, ALyingBoardIsCaughtByTheController) {
  // An answer whose q3 reading has its bit 20 flipped under a valid CRC: implausible (a
  // jump no axis makes in a cycle); the link and the servos work, so the controller stops the
  // arm itself, under control.
  const std::size_t q3 = rt::wire::kAnswerHeader + 4 * 2;
  // (The answer to the motion's 25th request, once: q3 is moving then, whatever the lead.)
  test::MotionStart motion;
  bool lied = false;
  const Outcome r = run_linked([&] {
    motion = {};
    lied = false;
    return Proxy::Fate([&](Proxy::Dir d, long, const std::vector<unsigned char>& b) {
      Proxy::Action a;
      if (d == Proxy::Dir::Request) motion.request(b);
      if (d == Proxy::Dir::Answer && motion.answer(b) == 25 && !lied) {
        lied = true;
        a.flip_bits = {static_cast<int>(q3 * 8 + 20)};
        a.recompute_crc = true;
      }
      return a;
    });
  }, "a lying board");
  expect_no_lie(r, "a lying board");
  ASSERT_TRUE(r.fault);
  EXPECT_EQ(r.fault->kind, rt::DriverFault::Kind::Implausible) << r.fault->what();
  EXPECT_TRUE(r.controlled);
}

TEST(WireFaults, RandomFaultsNeverMoveTheArmOffItsPlan) {
  // Seeded random fates for every datagram on the wire: flips, drops, duplicates, holds,
  // delays, replays. Whatever happens, the
  // property holds; a run without a fault did exactly the clean run's motion.
  int completed = 0, faulted = 0;
  for (unsigned seed = 1; seed <= 4; ++seed) {
    std::mt19937 rng(seed);
    const Outcome r = run([&](Proxy::Dir, long i, const std::vector<unsigned char>& b) {
      Proxy::Action a;
      const unsigned x = rng() % 1000;
      if (i < kFirstFaulty) return a;
      if (x < 30) a.flip_bits = {static_cast<int>(rng() % (b.size() * 8))};
      else if (x < 50) a.drop = true;
      else if (x < 70) a.duplicate = true;
      else if (x < 80) a.hold = true;
      else if (x < 90) a.replay = 1 + static_cast<int>(rng() % 5);
      else if (x < 95) a.delay_ms = static_cast<int>(rng() % 2);
      return a;
    });
    expect_no_lie(r, "seed " + std::to_string(seed));
    (r.fault ? faulted : completed) += 1;
  }
  EXPECT_EQ(completed + faulted, 4);
}
