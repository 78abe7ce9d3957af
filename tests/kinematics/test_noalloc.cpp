// The hot paths allocate nothing: counted by the global operator new of
// alloc_counter.cpp.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "common.hpp"

namespace kt {
long alloc_count();
}

using namespace kt;

TEST(NoAllocation, UpsArmMaps) {
  Vec phi = joints_ext(arm(), {10, 0, 60, 8, 6.4, 16.1, 0, 95, 80, 100}), q(10), back(10), warm(10);
  ASSERT_TRUE(arm().indirect(phi, q));
  ASSERT_TRUE(arm().direct(q, back));  // builds the look-up table (once)
  Pose T = arm().forward(phi);
  InverseOptions o;
  o.seed = &phi;
  Jacobian J;
  long before = alloc_count();
  for (int k = 0; k < 100; ++k) {
    Pose F = arm().forward(phi);
    (void)F;
    ASSERT_TRUE(arm().inverse(T, o, back));
    ASSERT_TRUE(arm().indirect(back, q));
    ASSERT_TRUE(arm().direct(q, warm, &phi));  // warm
    ASSERT_TRUE(arm().direct(q, warm));        // cold (table)
    arm().jacobian(phi, J);
  }
  EXPECT_EQ(alloc_count() - before, 0);
}

// The wrist's look-up table is built when the robot is loaded, not by the first cold start
// (which would allocate it, and take milliseconds inside a trajectory tick).
TEST(NoAllocation, LookUpTableIsBuiltWhenTheRobotIsLoaded) {
  auto r = default_robot();
  Vec phi = joints_ext(*r, {10, 0, 60, 8, 6.4, 16.1, 0, 95, 80, 100}), q(10), out(10);
  ASSERT_TRUE(r->indirect(phi, q));
  long before = alloc_count();
  ASSERT_TRUE(r->direct(q, out));  // the first cold start of this robot
  EXPECT_EQ(alloc_count() - before, 0);
  EXPECT_LT((out - phi).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(NoAllocation, GenericForwardAndNewtonInverse) {
  std::string text;
  {
    auto r = load_robot_file(robot_path("puma560.toml"));
    ASSERT_TRUE(r);
  }
  // Newton alone runs on the caller's thread without allocating, with a Data or without.
  std::ifstream f(robot_path("puma560.toml"));
  std::stringstream s;
  s << f.rdbuf();
  text = s.str();
  const std::string from = "solver = \"newton-slsqp\"";
  auto pos = text.find(from);
  ASSERT_NE(pos, std::string::npos);
  text.replace(pos, from.size(), "solver = \"newton\"");
  auto r = parse_robot(text, "puma-newton");
  std::mt19937_64 rng(9);
  Vec phi = random_joints(*r, rng, 0.1), out(6), q(6);
  Pose T = r->forward(phi);
  Data data(*r);
  InverseOptions o, od;
  Vec seed = phi;
  seed[0] += 0.05;
  o.seed = &seed;
  od.seed = &seed;
  od.data = &data;
  ASSERT_TRUE(r->inverse(T, o, out));
  long before = alloc_count();
  for (int k = 0; k < 50; ++k) {
    Pose F = r->forward(phi);
    (void)F;
    ASSERT_TRUE(r->inverse(T, o, out));
    ASSERT_TRUE(r->inverse(T, od, out));
    ASSERT_TRUE(r->indirect(out, q));
    ASSERT_TRUE(r->direct(q, out));
  }
  EXPECT_EQ(alloc_count() - before, 0);
  EXPECT_EQ(data.counters.calls, 50);
}

// A call that falls back to SLSQP uses the Data's NLopt object: no operator new (NLopt's own
// work arrays are C malloc, which this counter does not see). Without a Data the call
// creates a temporary solver (also C malloc) and does exactly the same work.
TEST(NoAllocation, SlsqpFallbackUsesTheDatasSolver) {
  auto r = load_robot_file(robot_path("puma560.toml"));
  Data data(*r);
  InverseOptions o;
  o.data = &data;
  Vec out(6);
  const Pose far = trans(0, 0, 0, 500, 0, 0);
  ASSERT_FALSE(r->inverse(far, o, out));
  ASSERT_EQ(data.counters.slsqp_fallbacks, 1);
  long before = alloc_count();
  ASSERT_FALSE(r->inverse(far, o, out));
  EXPECT_EQ(alloc_count() - before, 0);
  EXPECT_EQ(data.counters.slsqp_fallbacks, 2);
  KinResult with = r->inverse(far, o, out);
  KinResult without = r->inverse(far, InverseOptions{}, out);
  EXPECT_EQ(with.status, KinStatus::NoConvergence);
  EXPECT_EQ(without.status, KinStatus::NoConvergence);
  EXPECT_EQ(with.iterations, without.iterations);
}

TEST(NoAllocation, CounterWorks) {
  long before = alloc_count();
  void* p = ::operator new(16);
  ::operator delete(p);
  EXPECT_EQ(alloc_count() - before, 1);
}
