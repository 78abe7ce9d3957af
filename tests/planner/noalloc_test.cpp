// The trajectory task's work allocates nothing: sampling a planned timeline (point-to-point,
// blended, Cartesian) touches no heap. A counting operator new for this test binary.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "gantry_robot.hpp"
#include "ups/planner.hpp"

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace ups;

TEST(NoAllocation, SamplingTheTimelineAllocatesNothing) {
  test::GantryRobot robot;
  plan::Planner p(robot, robot.home());
  plan::Modal m;
  m.continuous = true;
  const long at_start = g_allocations.load();
  kin::Vec a(6), b(6);
  a << 40, 10, 0, 0.3, 0, 0;
  b << 10, 50, 20, -0.2, 0, 0;
  plan::MotionCommand c;
  c.modal = m;
  c.points = {kin::Position::actuator(a)};
  p.append(c);
  c.points = {kin::Position::actuator(b)};
  p.append(c);
  kin::Pose T = kin::Pose::Identity();
  T.translation() << 30, 30, 30;
  c.kind = plan::MotionKind::Line;
  c.points = {kin::Position::trans(T)};
  p.append(c);
  const long n = p.end_tick();
  ASSERT_GT(n, 100);
  ASSERT_GT(g_allocations.load(), at_start) << "the counter counts (planning a path allocates its table)";
  double sum = 0;
  const long before = g_allocations.load();
  for (long k = 0; k <= n; ++k) {
    const plan::Setpoint sp = p.sample(k);
    sum += sp.q[0] + sp.qd[1] + sp.qdd[2];
  }
  const long after = g_allocations.load();
  EXPECT_EQ(after - before, 0) << "allocations while sampling " << n + 1 << " ticks";
  EXPECT_TRUE(std::isfinite(sum));
}

TEST(NoAllocation, CheckingSetPointsAllocatesNothing) {
  // What the runtime will do for every set point it may send (its own stop ramps too): the
  // UPSarm with its workspace, direct and forward kinematics at each check.
  auto robot = kin::default_robot();
  plan::Planner p(*robot, robot->home());
  plan::MotionCommand c;
  c.modal = plan::Modal::defaults(robot->info());
  kin::Vec E(10);
  E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
  c.points = {kin::Position::actuator(E)};
  p.append(c);
  const plan::Limits limits(*robot);
  plan::Limits::Probe warm;
  ASSERT_FALSE(limits.check(robot->home(), kin::Vec::Zero(10), kin::Vec::Zero(10), warm));   // builds the wrist's table once
  const long n = p.end_tick();
  std::vector<plan::Setpoint> sps;
  for (long k = 0; k <= n; ++k) sps.push_back(p.sample(k));
  plan::Limits::Probe probe;
  int bad = 0;
  bool within = true;
  const long before = g_allocations.load();
  for (const auto& sp : sps) {
    if (limits.check(sp.q, sp.qd, sp.qdd, probe)) ++bad;
    limits.usage(sp.qd, sp.qdd, warm, within);
  }
  const long after = g_allocations.load();
  EXPECT_EQ(after - before, 0) << "allocations while checking " << sps.size() << " set points";
  EXPECT_EQ(bad, 0);
  EXPECT_EQ(probe.count, n + 1);
}
