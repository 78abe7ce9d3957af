// The real-time core's guarantees, with the clock thread running:
//   - it neither allocates nor frees, whatever it runs: the servo emulator, the UDP board
//     driver against an in-process board, a trace writer behind on_tick; point-to-point and
//     Cartesian motion, blends, a feed hold, a stop (a counting operator new/delete,
//     alloc_counter.cpp, read on the clock thread itself);
//   - it never waits for the planning thread: parked at its worst points (a segment planned
//     and not handed over, half pushed, in the middle of a wait, while freeing), the clock
//     goes on keeping its ticks. The tests synchronise on ticks reached, never on durations.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <memory>
#include <cstdio>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <thread>
#include <unistd.h>

#include "ups/session.hpp"

namespace alloc_test {
long allocs();
long frees();
}  // namespace alloc_test

using namespace ups;

namespace {

plan::MotionCommand single(int axis, double value, const plan::Modal& m, int line) {
  plan::MotionCommand c;
  c.loc = {std::make_shared<const std::string>("core.ups"), line, 1};
  c.single = plan::SingleAxis{kin::Space::Actuator, axis, value};
  c.modal = m;
  return c;
}

// Listing 2's E, then a straight line to F (a Cartesian path: a path table the core shares).
std::vector<plan::MotionCommand> program(const kin::Robot& robot) {
  plan::Modal m = plan::Modal::defaults(robot.info());
  std::vector<plan::MotionCommand> cmds;
  m.continuous = true;
  cmds.push_back(single(2, 40, m, 1));
  cmds.push_back(single(2, 20, m, 2));   // blended with the one before
  m.continuous = false;
  kin::Vec e(10);
  e << 5.0, 5.0, 64.5, 0, 0, 0, kin::deg2rad(1.2), kin::deg2rad(90), 9.8, 9.8;
  plan::MotionCommand toE;
  toE.points = {kin::Position::actuator(e)};
  toE.modal = m;
  toE.loc.line = 3;
  cmds.push_back(toE);
  kin::Vec f(10);
  f << 0, 0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0, kin::deg2rad(90), kin::deg2rad(90), kin::deg2rad(95.3);
  plan::MotionCommand toF;
  toF.kind = plan::MotionKind::Line;
  toF.points = {kin::Position::joint(f)};
  toF.modal = m;
  toF.loc.line = 4;
  cmds.push_back(toF);
  cmds.push_back(single(2, 30, m, 5));
  return cmds;
}

struct Counts {
  std::atomic<long> ticks{0};
  long first_allocs = 0, first_frees = 0;
  std::atomic<long> allocs{-1}, frees{-1};   // on the clock thread, from its first tick to its last
  long driver_first_allocs = 0, driver_first_frees = 0;
  std::atomic<long> driver_allocs{-1}, driver_frees{-1};   // ... of them inside the driver's calls
};

// Counts what the driver's own calls allocate and free, on the thread that calls them.
class Counted : public rt::Driver {
 public:
  explicit Counted(rt::Driver& d) : d_(d) {}
  mutable long allocs = 0, frees = 0;
  std::string name() const override { return d_.name(); }
  void start(const kin::Vec& q) override { count([&] { d_.start(q); }); }
  void send(const rt::Command& c) override { count([&] { d_.send(c); }); }
  void clock(double dt) override { count([&] { d_.clock(dt); }); }
  // Whatever the interface returns (a value or a reference to the driver's own).
  using Measured = decltype(std::declval<const rt::MotionDriver&>().measured());
  Measured measured() const override {
    const long a = alloc_test::allocs(), b = alloc_test::frees();
    Measured m = d_.measured();
    allocs += alloc_test::allocs() - a;
    frees += alloc_test::frees() - b;
    return m;
  }
  std::optional<rt::DriverFault> fault() const override { return d_.fault(); }
  int count() const override { return d_.count(); }
  void set_output(int n, bool on) override { d_.set_output(n, on); }
  bool output(int n) const override { return d_.output(n); }
  bool input(int n) const override { return d_.input(n); }
  void advance(double s) override { count([&] { d_.advance(s); }); }
  std::optional<double> next_event() const override { return d_.next_event(); }
  bool external() const override { return d_.external(); }
  bool carries_carriage() const override { return d_.carries_carriage(); }
  void start_carriage(double c) override { count([&] { d_.start_carriage(c); }); }
  double measured_carriage() const override { return d_.measured_carriage(); }

 private:
  template <class F>
  void count(F&& f) {
    const long a = alloc_test::allocs(), b = alloc_test::frees();
    f();
    allocs += alloc_test::allocs() - a;
    frees += alloc_test::frees() - b;
  }
  rt::Driver& d_;
};

// Runs the program in real time on `driver` with a trace writer behind on_tick; a feed hold
// during the line and an operator stop near the end. The counters are read on the clock
// thread at every tick: what it allocated and freed from its first tick to its last.
// `lost` (a board's run): set when the link was lost instead (the machine's load, at 4 ms of
// wall time per cycle), which the caller runs again.
// `cmds` (empty: program()) with the feed hold in segment `hold_in` and the stop in `stop_in`.
void run_counted(const kin::Robot& robot, rt::Driver& real, const std::vector<rt::AxisDynamics>& dynamics, Counts& n,
                 double time_scale = 50, std::shared_ptr<const rt::Feedforward> feedforward = nullptr,
                 bool* lost = nullptr, std::vector<plan::MotionCommand> cmds = {}, int hold_in = 4, int stop_in = 5) {
  if (cmds.empty()) cmds = program(robot);
  Counted driver(real);
  char path[] = "/tmp/ups_core_trace_XXXXXX";
  const int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  close(fd);
  {
    session::TraceWriter trace(robot, path, true, session::TraceWriter::ring_rows(robot, 50));
    rt::Controller::Options opt;
    opt.realtime = true;
    opt.time_scale = time_scale;
    opt.dynamics = dynamics;
    opt.feedforward = std::move(feedforward);
    rt::Controller ctl(robot, driver, opt);
    long paused_at = -1;
    bool stopped = false;
    ctl.on_tick([&](const rt::Command& c, const kin::Vec& m) {
      trace.row(c, m);
      const long k = n.ticks.fetch_add(1) + 1;
      if (k == 1) {
        n.first_allocs = alloc_test::allocs();
        n.first_frees = alloc_test::frees();
        n.driver_first_allocs = driver.allocs;
        n.driver_first_frees = driver.frees;
        return;
      }
      if (c.segment == hold_in && paused_at < 0) {
        paused_at = k;
        ctl.pause();
      }
      if (paused_at > 0 && k == paused_at + 40) ctl.resume();
      if (c.segment == stop_in && !stopped) {
        stopped = true;
        ctl.request_stop(rt::StopReason::Operator, "pendant");
      }
      n.allocs = alloc_test::allocs() - n.first_allocs;
      n.frees = alloc_test::frees() - n.first_frees;
      n.driver_allocs = driver.allocs - n.driver_first_allocs;
      n.driver_frees = driver.frees - n.driver_first_frees;
    });
    for (const auto& c : cmds) {
      try {
        ctl.submit(c);
      } catch (const rt::Stopped&) {
        break;
      }
    }
    const auto rep = ctl.finish();
    ASSERT_TRUE(rep);
    // A lost link, as the first stop or during the operator's stop (then the report's fault is
    // the stop's second event, and only its message says so).
    const bool link_lost =
        (rep->fault &&
         (rep->fault->kind == rt::DriverFault::Kind::LinkLost || rep->fault->kind == rt::DriverFault::Kind::LostLinkStop)) ||
        rep->message.find("no answer from the board") != std::string::npos ||
        rep->message.find("stopped the arm on a lost link") != std::string::npos;
    if (lost && link_lost) {
      *lost = true;
      EXPECT_FALSE(rep->controlled) << rep->message;
      EXPECT_TRUE(trace.close());
      std::remove(path);
      return;
    }
    EXPECT_EQ(rep->reason, rt::StopReason::Operator);
    EXPECT_EQ(rep->message, "pendant");
    EXPECT_TRUE(rep->controlled);
    EXPECT_GT(paused_at, 0);
    EXPECT_TRUE(trace.close());
  }
  std::remove(path);
}

}  // namespace

TEST(RealtimeAlloc, TheClockThreadNeitherAllocatesNorFreesWithTheServoEmulator) {
  auto robot = kin::default_robot();
  rt::ServoEmulator servo(robot->info());
  Counts n;
  run_counted(*robot, servo, servo.model(), n);
  EXPECT_GT(n.ticks.load(), 200);
  EXPECT_EQ(n.allocs.load(), 0) << "allocations on the clock thread (" << n.driver_allocs.load() << " in the driver)";
  EXPECT_EQ(n.frees.load(), 0) << "frees on the clock thread (" << n.driver_frees.load() << " in the driver)";
}

// The rigid-body plant (the configuration-dependent model the emulator updates every cycle)
// and the configuration-dependent feedforward (Eqs. 47–48, computed on the clock's path for
// every set point, with the payload the segments carry): neither allocates.
TEST(RealtimeAlloc, TheClockThreadNeitherAllocatesNorFreesWithTheRigidBodyPlantAndFeedforward) {
  auto robot = kin::default_robot();
  ASSERT_TRUE(robot->info().dynamics) << "the UPSarm's description has [dynamics]";
  rt::ServoEmulator servo(*robot);
  Counts n;
  run_counted(*robot, servo, servo.model(), n, 50, std::make_shared<const rt::Feedforward>(*robot, rt::FeedforwardMode::Full));
  EXPECT_GT(n.ticks.load(), 200);
  EXPECT_EQ(n.allocs.load(), 0) << "allocations on the clock thread (" << n.driver_allocs.load() << " in the driver)";
  EXPECT_EQ(n.frees.load(), 0) << "frees on the clock thread (" << n.driver_frees.load() << " in the driver)";
}

// Each mode's compute on its own, counted on this thread: the paper's (its own actuator model)
// and the full model's, with and without a payload, at rest and moving.
TEST(RealtimeAlloc, TheFeedforwardOfEveryModeNeitherAllocatesNorFrees) {
  auto robot = kin::default_robot();
  const int na = robot->num_actuators();
  for (auto mode : {rt::FeedforwardMode::Off, rt::FeedforwardMode::Paper, rt::FeedforwardMode::Full}) {
    const rt::Feedforward ff(*robot, mode);
    kin::Vec f = kin::Vec::Zero(na), qd = kin::Vec::Constant(na, 0.1), qdd = kin::Vec::Constant(na, -0.5);
    const kin::Vec q = robot->home();
    const long a = alloc_test::allocs(), b = alloc_test::frees();
    double sum = 0;
    for (double payload : {0.0, 20.0}) {
      ff.compute(q, qd, qdd, payload, f);
      sum += f.sum();
      ff.compute(q, kin::Vec::Zero(na), kin::Vec::Zero(na), payload, f);
      sum += f.sum();
    }
    EXPECT_EQ(alloc_test::allocs() - a, 0) << rt::feedforward_mode_name(mode);
    EXPECT_EQ(alloc_test::frees() - b, 0) << rt::feedforward_mode_name(mode);
    if (mode == rt::FeedforwardMode::Off) EXPECT_EQ(sum, 0.0);
    else EXPECT_TRUE(std::isfinite(sum) && sum != 0.0) << rt::feedforward_mode_name(mode);
  }
}

constexpr double kBoardScale = 8.0;   // the net tests' time scale: a round trip fits a period

TEST(RealtimeAlloc, TheClockThreadNeitherAllocatesNorFreesWithTheBoardDriver) {
  auto robot = kin::default_robot();
  // The board paces the wire at the trajectory period of its time scale (the controller's,
  // as upsrun --realtime --time-scale gives both): a clock faster than the board's is refused.
  // A link the machine's load lost (a cycle is 4 ms of wall time) is a run again, up to 8 in all.
  rt::ServoBoard::Options bopt;
  bopt.time_scale = kBoardScale;
  for (int attempt = 1;; ++attempt) {
    rt::ServoBoard board(robot->info(), bopt);
    std::thread serving([&] { board.serve(); });
    bool lost = false;
    {
      auto model = rt::default_dynamics(robot->info());
      rt::NetDriver net(robot->info(), model, "127.0.0.1", board.port(), 200, kBoardScale);
      net.start(robot->home());   // before the clock, as upsrun does
      Counts n;
      run_counted(*robot, net, model, n, kBoardScale, nullptr, attempt < 8 ? &lost : nullptr);
      if (lost) {
        board.stop();
        serving.join();
        continue;
      }
      EXPECT_GT(n.ticks.load(), 200);
      // The controller, the trace writer and everything but the board driver's own calls: none.
      EXPECT_EQ(n.allocs.load() - n.driver_allocs.load(), 0) << "allocations on the clock thread outside the driver";
      EXPECT_EQ(n.frees.load() - n.driver_frees.load(), 0) << "frees on the clock thread outside the driver";
      // The board driver's own exchange: allocation-free in the driver that encodes into its own
      // buffers and whose measured() is a reference to them (from protocol version 3); the driver of
      // version 2 allocated per exchange, and its count is recorded instead.
      RecordProperty("net_driver_allocations", std::to_string(n.driver_allocs.load()));
      RecordProperty("net_driver_ticks", std::to_string(n.ticks.load()));
      if constexpr (std::is_reference_v<Counted::Measured>) {
        EXPECT_EQ(n.driver_allocs.load(), 0) << "allocations in the board driver";
        EXPECT_EQ(n.driver_frees.load(), 0) << "frees in the board driver";
      } else if (n.driver_allocs.load() != 0) {
        std::printf("note: the board driver allocated %ld times and freed %ld times in %ld ticks\n", n.driver_allocs.load(),
                    n.driver_frees.load(), n.ticks.load());
      }
    }
    board.stop();
    serving.join();
    break;
  }
}

// The carriage's axis on the clock: a carriage move with a feed hold in it (the ramp down, the
// hold, the ramp up and the trim with the carriage in the rate), then a stop in the middle of
// a second one, on the servo emulator's carriage plant and a trace with the carriage's columns.
TEST(RealtimeAlloc, TheClockThreadNeitherAllocatesNorFreesWithACarriageMove) {
  auto robot = kin::default_robot();
  ASSERT_TRUE(robot->info().carriage);
  rt::ServoEmulator servo(*robot);
  plan::Modal m = plan::Modal::defaults(robot->info());
  m.speed = m.acceleration = m.deceleration = 1;   // 2 in/s, 2 in/s²: short moves
  auto carriage = [&](double z, int line) {
    plan::MotionCommand c;
    c.kind = plan::MotionKind::Carriage;
    c.carriage = z;
    c.modal = m;
    c.loc = {std::make_shared<const std::string>("core.ups"), line, 1};
    return c;
  };
  std::vector<plan::MotionCommand> cmds = {single(2, 40, m, 1), carriage(3, 2), carriage(0.5, 3)};
  Counts n;
  run_counted(*robot, servo, servo.model(), n, 50, std::make_shared<const rt::Feedforward>(*robot, rt::FeedforwardMode::Full),
              nullptr, cmds, 2, 3);
  EXPECT_GT(n.ticks.load(), 100);
  EXPECT_EQ(n.allocs.load(), 0) << "allocations on the clock thread (" << n.driver_allocs.load() << " in the driver)";
  EXPECT_EQ(n.frees.load(), 0) << "frees on the clock thread (" << n.driver_frees.load() << " in the driver)";
}

TEST(RealtimeAlloc, TheClockThreadNeitherAllocatesNorFreesWithTheIdealDriver) {
  auto robot = kin::default_robot();
  rt::IdealDriver ideal(robot->num_actuators());
  Counts n;
  run_counted(*robot, ideal, {}, n);
  EXPECT_GT(n.ticks.load(), 200);
  EXPECT_EQ(n.allocs.load(), 0);
  EXPECT_EQ(n.frees.load(), 0);
}

// The planning thread parked at each of its points, holding whatever it holds there: the
// clock thread keeps its ticks (here: 60 more ticks pass while it is parked), the arm finishes
// what it had and holds at rest, and when the planning thread goes on, the run completes as
// planned, at rest on the last target.
TEST(RealtimePark, TheClockKeepsItsTicksWhileThePlanningThreadIsParked) {
  using P = rt::Controller::PlanningPoint;
  for (P point : {P::Planned, P::MidPush, P::Waiting, P::Freeing}) {
    auto robot = kin::default_robot();
    rt::IdealDriver d(robot->num_actuators());
    std::atomic<long> ticks{0};
    std::atomic<long> parked_at{-1};
    std::atomic<bool> release{false};
    std::atomic<int> parks{0};
    long held = 0;   // ticks of the feed hold before any parking (the clock thread's)
    rt::Controller::Options opt;
    opt.realtime = true;
    opt.time_scale = 100;
    opt.planning_hook = [&](P p) {
      if (p != point || parks.fetch_add(1) != 0) return;   // the first time it gets there
      parked_at = ticks.load();
      while (!release.load()) release.wait(false);       // parked until the clock has gone on
    };
    rt::Controller ctl(*robot, d, opt);
    ctl.on_tick([&](const rt::Command&, const kin::Vec&) {
      const long k = ticks.fetch_add(1) + 1;
      const long at = parked_at.load();
      if (at >= 0 && k >= at + 60 && !release.load()) {
        release = true;
        release.notify_all();
      }
      // Resumed once the parking is over; or, when the hold came before the planning thread
      // got to its point (the Freeing point needs a segment the core is done with, and the
      // hold may come inside the first), after 100 ticks of it, so that it gets there.
      if (ctl.paused() && (release.load() || (parked_at.load() < 0 && ++held > 100))) ctl.resume();
    });
    plan::Modal m = plan::Modal::defaults(robot->info());
    m.speed = 0.5;
    for (int i = 0; i < 6; ++i) ctl.submit(single(2, i % 2 ? 30 : 20, m, i + 1));
    // A feed hold, then a wait for the arm: however far the clock got meanwhile, the planning
    // thread waits here (the clock's on_tick resumes once the parking is over).
    ctl.pause();
    ctl.sync();
    EXPECT_FALSE(ctl.finish()) << "point " << static_cast<int>(point);
    EXPECT_TRUE(release.load()) << "point " << static_cast<int>(point) << ": never parked";
    EXPECT_GE(ticks.load(), parked_at.load() + 60);
    EXPECT_EQ(ctl.here()[2], 30.0);
    const auto st = ctl.timing();
    EXPECT_GT(st.clock_periods, 0);
  }
}

// A continuous path the planning thread could not keep up with: the second segment is handed
// over (parked at Planned) only after the first has come to rest, past its blend's start. The
// core starts it at rest instead, the report says no blend, the run counts it and names its
// line, and the arm still ends on the target.
TEST(RealtimePark, ASegmentHandedOverAfterItsBlendsStartIsStartedAtRestAndCounted) {
  using P = rt::Controller::PlanningPoint;
  auto robot = kin::default_robot();
  rt::IdealDriver d(robot->num_actuators());
  std::atomic<long> ticks{0};
  std::atomic<long> release_at{-1};   // the tick after which the parked thread goes on
  std::atomic<bool> release{false};
  std::atomic<int> planned{0};
  rt::Controller::Options opt;
  opt.realtime = true;
  opt.time_scale = 20;   // 1.6 ms a tick: the second segment is planned (and proposed blended) well inside the first
  opt.planning_hook = [&](P p) {
    if (p != P::Planned || planned.fetch_add(1) != 1) return;   // the second segment
    while (!release.load()) release.wait(false);
  };
  rt::Controller ctl(*robot, d, opt);
  ctl.on_tick([&](const rt::Command&, const kin::Vec&) {
    const long k = ticks.fetch_add(1) + 1;
    const long at = release_at.load();
    if (at >= 0 && k >= at && !release.load()) {
      release = true;
      release.notify_all();
    }
  });
  plan::Modal m = plan::Modal::defaults(robot->info());
  m.continuous = true;
  ctl.submit(single(2, 40, m, 1));
  release_at = ctl.end_tick() + 5;   // the first has ended: its blend window is long gone
  ctl.submit(single(2, 20, m, 2));
  ctl.sync();
  EXPECT_FALSE(ctl.finish());
  EXPECT_EQ(ctl.here()[2], 20.0);
  const auto st = ctl.timing();
  EXPECT_EQ(st.missed_blends, 1);
  EXPECT_EQ(st.first_missed_blend.line, 2);
  const auto r = ctl.report();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].blend_ticks, 0);
  EXPECT_GE(r[1].start_tick, r[0].end_tick);
}

// A fault is worded where it is found, on the clock thread: the following-error monitor's, the
// plausibility check's and a DriverFault kept and copied allocate nothing (the text lives in
// the object); a text beyond the capacity is cut and marked, never overrun.
TEST(RealtimeAlloc, AFaultIsWordedAndKeptWithoutAllocating) {
  auto robot = kin::default_robot();
  const rt::FollowingErrorMonitor monitor(robot->info());
  rt::PlausibilityCheck plausible(robot->info());
  rt::Command c;
  c.tick = 17;
  c.q = robot->home();
  kin::Vec measured = c.q;
  measured[2] += 1.0;   // an inch off on q3
  std::vector<std::int32_t> counts(robot->num_actuators(), 0);
  for (int i = 0; i < robot->num_actuators(); ++i) counts[i] = rt::to_counts(robot->info().actuators[i], c.q[i]);
  counts[4] = rt::PlausibilityCheck::kSentinel;   // q5's encoder: an overflow
  std::optional<rt::DriverFault> kept;
  const long a = alloc_test::allocs(), f = alloc_test::frees();
  auto fe = monitor.check(c, measured);
  auto im = plausible.check(17, counts);
  if (fe) kept = *fe;
  const long allocs = alloc_test::allocs() - a, frees = alloc_test::frees() - f;
  EXPECT_EQ(allocs, 0);
  EXPECT_EQ(frees, 0);
  ASSERT_TRUE(fe && im && kept);
  EXPECT_EQ(fe->kind, rt::DriverFault::Kind::FollowingError);
  EXPECT_EQ(fe->axis, 2);
  EXPECT_NE(std::string(kept->what()).find("following error at tick 17: actuator 3 (q3) commanded"), std::string::npos)
      << kept->what();
  EXPECT_NE(std::string(im->what()).find("an encoder overflow or sentinel value"), std::string::npos) << im->what();
  const std::string longer(2000, 'x');
  const rt::DriverFault cut(rt::DriverFault::Kind::Protocol, 1, -1, longer);
  const std::string text = cut.what();
  EXPECT_EQ(text.size(), rt::DriverError::kCapacity - 1);
  EXPECT_EQ(text.substr(text.size() - 3), "...");
}
