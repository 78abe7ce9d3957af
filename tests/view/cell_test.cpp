// The cell behind the cell view, without a browser: jogs are checked programs, a stop at rest
// does not reach the next run, teach writes a file a program includes, and the clock thread's
// ring hands every tick over. Real time (the cell always is) at a fast clock; the suite is
// Realtime* so the TSan tree runs it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "cell.hpp"

namespace {

using namespace ups;
namespace fs = std::filesystem;

struct Fixture {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  session::Drivers drivers = session::make_drivers("ideal", *robot, {}, false);
  fs::path dir = fs::temp_directory_path() / ("ups-cell-test-" + std::to_string(::getpid()));
  std::unique_ptr<view::Cell> cell;
  std::atomic<int> signal{0};
  explicit Fixture(const std::string& program = "", double time_scale = 50) {
    fs::create_directories(dir);
    view::Cell::Config cfg;
    cfg.time_scale = time_scale;
    if (!program.empty()) {
      cfg.script = (dir / "p.ups").string();
      std::ofstream(cfg.script) << program;
    }
    cfg.positions = (dir / "taught.ups").string();
    cell = std::make_unique<view::Cell>(*robot, drivers, cfg, &signal);
  }
  ~Fixture() {
    cell->shutdown();
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  view::CellStatus wait_idle() {
    for (;;) {
      auto s = cell->status();
      if (!s.busy) return s;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  double q(int i) { return kin::to_external(robot->info().actuators[i].unit, cell->commanded()[i]); }
};

TEST(RealtimeCell, AStepJogMovesOneActuatorByItsStepAndAContinuousOneStopsWithinTheTravel) {
  Fixture f("", 10);
  const double q3 = f.q(2);
  view::JogRequest j;
  j.axis = 2;
  j.step = 2.5;
  j.fraction = 1.0;
  ASSERT_EQ(f.cell->jog(j), "");
  auto s = f.wait_idle();
  EXPECT_EQ(s.exit, 0) << s.outcome;
  EXPECT_NEAR(f.q(2), q3 + 2.5, 1e-12);
  // Beyond the travel a step is clamped to it.
  j.dir = -1;
  j.step = 1000;
  ASSERT_EQ(f.cell->jog(j), "");
  f.wait_idle();
  const double lo = kin::to_external(kin::Unit::Inch, f.robot->info().actuators[2].min);
  EXPECT_NEAR(f.q(2), lo, 1e-12);
  // Continuous: runs until released, and the release is a controlled stop.
  view::TickSample t;
  while (f.cell->pop(t)) {
  }
  j.dir = 1;
  j.continuous = true;
  // 1 % of q3's 57.3 in/s at the clock 10 times faster: the 69 in of travel take 12 s of wall
  // time, the 1 in the test waits for before it releases a fifth of one.
  j.fraction = 0.01;
  ASSERT_EQ(f.cell->jog(j), "");
  const int run = f.cell->status().run;
  EXPECT_NE(f.cell->jog(j), "") << "a second jog while one runs is refused";
  const auto guard = std::chrono::steady_clock::now() + std::chrono::seconds(60);   // a hang's guard only
  double at = lo;
  while (at < lo + 1 && std::chrono::steady_clock::now() < guard) {   // the ring shows this jog 1 in on its way
    if (f.cell->pop(t)) {
      if (t.run == run) at = t.q[2];
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  ASSERT_GE(at, lo + 1) << f.cell->status().outcome << " busy " << f.cell->status().busy << " q3 " << f.q(2) << " dropped " << f.cell->status().dropped;
  f.cell->jog_release();
  s = f.wait_idle();
  EXPECT_NE(s.stop.find("operator"), std::string::npos) << s.stop << " " << s.outcome;
  EXPECT_GE(f.q(2), lo + 1);
  EXPECT_LT(f.q(2), 73.6);
}

TEST(RealtimeCell, AStopAtRestDoesNotStopTheNextRun) {
  Fixture f("move @3 20\n");
  f.cell->stop();
  f.cell->pause();   // a hold asked for at rest is not kept for the next run either
  ASSERT_EQ(f.cell->run_program(), "");
  const auto s = f.wait_idle();
  EXPECT_EQ(s.exit, 0) << s.outcome;
  EXPECT_NEAR(f.q(2), 20, 1e-12);
}

TEST(RealtimeCell, JogsInJointAndCartesianSpaceAreCheckedMotions) {
  Fixture f("move @3 40\n");
  ASSERT_EQ(f.cell->run_program(), "");
  f.wait_idle();
  kin::Vec phi;
  ASSERT_TRUE(f.robot->direct(f.cell->commanded(), phi));
  const kin::Pose T0 = f.robot->forward(phi);
  view::JogRequest j;
  j.space = view::JogSpace::Cartesian;
  j.axis = 2;   // z
  j.step = 1.5;
  ASSERT_EQ(f.cell->jog(j), "");
  auto s = f.wait_idle();
  ASSERT_EQ(s.exit, 0) << s.outcome;
  ASSERT_TRUE(f.robot->direct(f.cell->commanded(), phi));
  const kin::Pose T1 = f.robot->forward(phi);
  EXPECT_NEAR(T1.translation().z() - T0.translation().z(), 1.5, 1e-6);
  EXPECT_NEAR(T1.translation().x(), T0.translation().x(), 1e-6);
  // A joint step beyond the joint's limit is clamped to it; a continuous Cartesian jog into
  // the limits ends with the planner's refusal and the arm at rest within them.
  j.space = view::JogSpace::Joint;
  j.axis = 2;
  j.step = 1000;
  ASSERT_EQ(f.cell->jog(j), "");
  s = f.wait_idle();
  ASSERT_TRUE(f.robot->direct(f.cell->commanded(), phi));
  EXPECT_LE(phi[2], f.robot->info().joints[2].max + 1e-9) << s.outcome;
  EXPECT_EQ(f.robot->actuator_out_of_limits(f.cell->commanded()), -1);
}

TEST(RealtimeCell, TeachWritesAPositionAProgramCanInclude) {
  Fixture f("move @3 33\n");
  ASSERT_EQ(f.cell->run_program(), "");
  f.wait_idle();
  ASSERT_EQ(f.cell->teach("P1"), "");
  ASSERT_EQ(f.cell->teach("P2"), "");
  ASSERT_EQ(f.cell->teach("P1"), "");   // replaced, not repeated
  EXPECT_NE(f.cell->teach("two words"), "");
  EXPECT_NE(f.cell->teach("while"), "");
  std::ifstream in(f.cell->config().positions);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(text.find("P1 = actuator(0, 0, 33, 0, 0, 0, 0, 90, 9.8, 9.8)"), text.rfind("P1 = "));
  EXPECT_NE(text.find("P2 = actuator("), std::string::npos);
  const fs::path prog = f.dir / "use.ups";
  std::ofstream(prog) << "include \"taught.ups\"\nprint P1[3]\n";
  auto c = lang::compile_file(prog.string(), *f.robot);
  EXPECT_TRUE(c.program) << (c.errors.empty() ? "" : lang::format(c.errors[0]));
}

TEST(RealtimeCell, TheRingHandsOverEveryTickInOrder) {
  view::SpscRing<view::TickSample, 8> ring;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (long k = 0; k < 3000; ++k) {
      view::TickSample s;
      s.tick = k;
      while (!ring.push(s)) std::this_thread::yield();
    }
    done = true;
  });
  long next = 0;
  view::TickSample s;
  while (next < 3000) {
    if (ring.pop(s)) {
      ASSERT_EQ(s.tick, next);
      ++next;
    } else {
      std::this_thread::yield();   // a busy machine may run both threads on one core
    }
  }
  producer.join();
  EXPECT_FALSE(ring.pop(s));
  // A full ring drops and counts, it never waits.
  view::SpscRing<view::TickSample, 8> full;
  int pushed = 0;
  for (int k = 0; k < 10; ++k) pushed += full.push(s);
  EXPECT_EQ(pushed, 8);
  EXPECT_EQ(full.dropped(), 2);
}

}  // namespace
