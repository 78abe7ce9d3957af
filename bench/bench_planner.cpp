// Planner and trajectory benchmarks: planning one 10-actuator point-to-point segment (the
// planning task's work for a `move`: since plan::Limits, every one of its set points is
// checked, with the direct kinematics for the joint limits), a straight line of the TCP, one
// set point through plan::Limits, and one trajectory tick (the trajectory task's work every
// 32 ms: sample the plan, hand the set point to the driver).
#include <benchmark/benchmark.h>

#include <vector>

#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

plan::MotionCommand move_all(const kin::Robot& r, double f) {
  kin::Vec q(r.num_actuators());
  for (int i = 0; i < q.size(); ++i) {
    const auto& a = r.info().actuators[i];
    q[i] = a.home + f * (a.max - a.home) * 0.5;
  }
  plan::MotionCommand c;
  c.points.push_back(kin::Position::actuator(q));
  c.modal = plan::Modal::defaults(r.info());
  return c;
}

void BM_PlanPointToPoint10(benchmark::State& st) {
  auto robot = kin::default_robot();
  plan::Planner p(*robot, robot->home());
  auto cmd = move_all(*robot, 0.7);
  for (auto _ : st) {
    plan::Segment s = p.plan(cmd);
    benchmark::DoNotOptimize(s);
  }
  st.counters["ticks"] = p.plan(cmd).law.total_ticks();
}
BENCHMARK(BM_PlanPointToPoint10);

// The same robot without its [workspace] box: what the workspace check costs.
std::unique_ptr<kin::Robot> robot_without_workspace() {
  std::string text(kin::default_robot_toml());
  const auto a = text.find("[workspace]");
  const auto b = text.find("\n[", a + 1);
  text.erase(a, b + 1 - a);
  return kin::parse_robot(text, "upsarm without workspace");
}

void BM_PlanPointToPoint10_NoWorkspace(benchmark::State& st) {
  auto robot = robot_without_workspace();
  plan::Planner p(*robot, robot->home());
  auto cmd = move_all(*robot, 0.7);
  for (auto _ : st) {
    plan::Segment s = p.plan(cmd);
    benchmark::DoNotOptimize(s);
  }
  st.counters["ticks"] = p.plan(cmd).law.total_ticks();
}
BENCHMARK(BM_PlanPointToPoint10_NoWorkspace);

// A straight line of the TCP on the UPSarm: Listing 2's E → F (IK at the nodes, the hull
// tangents, the timing loop over every tick, then every set point through Limits).
void BM_PlanLineEtoF(benchmark::State& st) {
  auto robot = kin::default_robot();
  kin::Vec E(10), F(10);
  E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
  F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
  plan::MotionCommand c;
  c.kind = plan::MotionKind::Line;
  c.points.push_back(kin::Position::joint(F));
  c.modal = plan::Modal::defaults(robot->info());
  plan::Planner p(*robot, E);
  for (auto _ : st) {
    plan::Segment s = p.plan(c);
    benchmark::DoNotOptimize(s);
  }
  st.counters["ticks"] = p.plan(c).law.total_ticks();
}
BENCHMARK(BM_PlanLineEtoF);

// One set point through plan::Limits::check (what the runtime will do for every set point
// it may send): travel, speed, acceleration, velocity step, the direct map (warm) and the
// joint limits, the TCP against the workspace. Arg 1: the robot without its workspace.
void BM_LimitsCheck(benchmark::State& st) {
  auto robot = st.range(0) ? robot_without_workspace() : kin::default_robot();
  plan::Planner p(*robot, robot->home());
  p.append(move_all(*robot, 0.7));
  std::vector<plan::Setpoint> sps;
  for (long k = 0; k <= p.end_tick(); ++k) sps.push_back(p.sample(k));
  const plan::Limits limits(*robot);
  plan::Limits::Probe probe;
  std::size_t i = 0;
  for (auto _ : st) {
    const plan::Setpoint& sp = sps[i];
    auto v = limits.check(sp.q, sp.qd, sp.qdd, probe);
    benchmark::DoNotOptimize(v);
    if (++i == sps.size()) {
      i = 0;
      probe = {};
    }
  }
}
BENCHMARK(BM_LimitsCheck)->Arg(0)->Arg(1);

void BM_PlanBlendedPair(benchmark::State& st) {
  auto robot = kin::default_robot();
  auto a = move_all(*robot, 0.7), b = move_all(*robot, 0.2);
  a.modal.continuous = b.modal.continuous = true;
  for (auto _ : st) {
    plan::Planner p(*robot, robot->home());
    p.append(a);
    p.append(b);
    benchmark::DoNotOptimize(p.end_tick());
  }
}
BENCHMARK(BM_PlanBlendedPair);

// Timeline::attach alone (what a real-time runtime does inside its lock): two planned
// segments, the second blended into the first, the transition checked at each of its ticks
// and across both joins. Arg: the first segment's deceleration in percent (a longer
// transition has more ticks to check).
void BM_AttachBlended(benchmark::State& st) {
  auto robot = kin::default_robot();
  auto a = move_all(*robot, 0.7), b = move_all(*robot, 0.2);
  a.modal.continuous = b.modal.continuous = true;
  a.modal.deceleration = st.range(0) / 100.0;
  const plan::Segment sa = plan::plan(*robot, a, robot->home());
  const plan::Segment sb = plan::plan(*robot, b, sa.q1);
  int blend = 0;
  for (auto _ : st) {
    plan::Timeline tl(*robot, robot->home());
    tl.attach(sa, 0);
    blend = tl.attach(sb, 0).blended_in ? tl.segments()[0].blend_ticks() : -1;
    benchmark::DoNotOptimize(blend);
  }
  st.counters["blend_ticks"] = blend;
}
BENCHMARK(BM_AttachBlended)->Arg(20)->Arg(5);

void BM_TrajectoryTick(benchmark::State& st) {
  auto robot = kin::default_robot();
  plan::Planner p(*robot, robot->home());
  auto a = move_all(*robot, 0.7), b = move_all(*robot, 0.2);
  a.modal.continuous = true;
  p.append(a);
  p.append(b);
  const long n = p.end_tick();
  rt::IdealDriver d(robot->num_actuators());
  long k = 0;
  for (auto _ : st) {
    plan::Setpoint sp = p.sample(k);
    d.send({k, sp.q, sp.qd, sp.qdd, kin::Vec::Zero(robot->num_actuators())});
    benchmark::DoNotOptimize(d);
    if (++k > n) k = 0;
  }
}
BENCHMARK(BM_TrajectoryTick);

void BM_TrajectoryTickChecked(benchmark::State& st) {
  // What the controller's trajectory task does per tick: sample the timeline, check the set
  // point against every absolute limit (plan::Limits, effective joints through the direct
  // map and the workspace included), compute the feedforward, hand it to the driver.
  auto robot = kin::default_robot();
  plan::Planner p(*robot, robot->home());
  auto a = move_all(*robot, 0.7), b = move_all(*robot, 0.2);
  a.modal.continuous = true;
  p.append(a);
  p.append(b);
  const long n = p.end_tick();
  const plan::Limits limits(*robot);
  plan::Limits::Probe probe = plan::Limits::Probe::after(kin::Vec::Zero(robot->num_actuators()));
  const auto dyn = rt::default_dynamics(robot->info());
  rt::IdealDriver d(robot->num_actuators());
  long k = 0;
  for (auto _ : st) {
    plan::Setpoint sp = p.sample(k);
    benchmark::DoNotOptimize(limits.check(sp.q, sp.qd, sp.qdd, probe));
    d.send({k, sp.q, sp.qd, sp.qdd, rt::feedforward(dyn, sp.qd, sp.qdd)});
    benchmark::DoNotOptimize(d);
    if (++k > n) {
      k = 0;
      probe = plan::Limits::Probe::after(kin::Vec::Zero(robot->num_actuators()));
    }
  }
}
BENCHMARK(BM_TrajectoryTickChecked);

void BM_IdleWait(benchmark::State& st) {
  // `wait 100000` on the servo emulator in virtual time: idle time passes in one step.
  auto robot = kin::default_robot();
  for (auto _ : st) {
    rt::ServoEmulator servo(robot->info());
    rt::Controller::Options opt;
    opt.dynamics = servo.model();
    rt::Controller c(*robot, servo, opt);
    c.dwell(100000);
    benchmark::DoNotOptimize(c.now());
  }
}
BENCHMARK(BM_IdleWait)->Unit(benchmark::kMillisecond);

void BM_ControllerListing1(benchmark::State& st) {
  // The whole of Listing 1 in virtual time: plan both segments, run 270 trajectory ticks.
  auto robot = kin::default_robot();
  for (auto _ : st) {
    rt::IdealDriver d(robot->num_actuators());
    rt::Controller c(*robot, d);
    plan::Modal m = plan::Modal::defaults(robot->info());
    m.acceleration = 0.5;
    plan::MotionCommand c1;
    c1.single = plan::SingleAxis{kin::Space::Actuator, 2, 50.75};
    c1.modal = m;
    c.submit(c1);
    m.speed = 0.15;
    m.acceleration = 0.2;
    m.accel_profile = m.decel_profile = plan::Profile::Square;
    plan::MotionCommand c2;
    c2.single = plan::SingleAxis{kin::Space::Joint, 2, kin::deg2rad(90)};
    c2.modal = m;
    c.submit(c2);
    c.sync();
    benchmark::DoNotOptimize(c.now());
  }
}
BENCHMARK(BM_ControllerListing1);

}  // namespace

BENCHMARK_MAIN();
