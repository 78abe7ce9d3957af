// The servo emulator's speed: how many times faster than real time it runs ten axes of the
// UPSarm's rigid-body plant (docs/performance.md). The set points and their feedforward are
// made once, before the timing, by the controller on an ideal driver (a point-to-point move
// of all ten axes out and back, then Listing 2's three segments); each iteration runs the
// whole trajectory on a fresh emulator: start, then per trajectory cycle one send and 32
// servo samples. `realtime_x` is emulated seconds per CPU second.
#include <benchmark/benchmark.h>

#include <memory>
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
  c.modal.payload = 70;
  return c;
}

struct Trajectory {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  std::vector<rt::Command> commands;
  Trajectory() {
    rt::IdealDriver ideal(robot->num_actuators());
    rt::Controller::Options opt;
    opt.feedforward = std::make_shared<const rt::Feedforward>(*robot, rt::FeedforwardMode::Full);
    rt::Controller ctl(*robot, ideal, opt);
    ctl.on_tick([&](const rt::Command& c, const kin::Vec&) { commands.push_back(c); });
    ctl.submit(move_all(*robot, 0.7));
    auto back = move_all(*robot, 0.0);
    ctl.submit(back);
    kin::Vec E(10), F(10);
    E << 5.0, 5.0, 64.5, 0.0, 0.0, 0.0, kin::deg2rad(1.2), kin::deg2rad(90.0), 9.8, 9.8;
    F << 0.0, 0.0, kin::deg2rad(72.3), 9.5, 7.6, 19.1, 0.0, kin::deg2rad(90.0), kin::deg2rad(90.0), kin::deg2rad(95.3);
    kin::Pose G = kin::Pose::Identity();
    G.linear() = kin::rxyz(kin::deg2rad(-10), kin::deg2rad(-10), kin::deg2rad(62.6));
    G.translation() << 125, -2, 10;
    plan::MotionCommand c;
    c.modal = plan::Modal::defaults(robot->info());
    c.modal.payload = 70;
    c.points = {kin::Position::actuator(E)};
    ctl.submit(c);
    c.kind = plan::MotionKind::Line;
    c.points = {kin::Position::joint(F)};
    ctl.submit(c);
    c.points = {kin::Position::trans(G)};
    ctl.submit(c);
    ctl.sync();
  }
};

const Trajectory& trajectory() {
  static Trajectory t;
  return t;
}

void run(benchmark::State& st, bool every_sample) {
  const Trajectory& tr = trajectory();
  rt::ServoOptions so;
  so.package_lb = 70;
  so.update_every_sample = every_sample;
  const double tick = tr.robot->info().timing.tick_ms / 1000.0;
  for (auto _ : st) {
    rt::ServoEmulator servo(*tr.robot, so);
    servo.start(tr.robot->home());
    for (const auto& c : tr.commands) {
      servo.send(c);
      for (int s = 0; s < 32; ++s) servo.clock(0.001);
    }
    benchmark::DoNotOptimize(servo.measured());
    if (servo.fault()) st.SkipWithError("the servos tripped");
  }
  const double emulated = static_cast<double>(tr.commands.size()) * tick;
  st.counters["emulated_s"] = emulated;
  st.counters["realtime_x"] = benchmark::Counter(emulated, benchmark::Counter::kIsIterationInvariantRate);
  // (ns per servo sample of all ten axes = 10^6 / realtime_x.)
}

// The emulator as shipped: the plant's inertia and bias once per trajectory cycle.
void BM_ServoEmulator10Axes(benchmark::State& st) { run(st, false); }
BENCHMARK(BM_ServoEmulator10Axes)->Unit(benchmark::kMillisecond);

// The reference: the rigid-body model evaluated at every servo sample.
void BM_ServoEmulator10AxesModelEverySample(benchmark::State& st) { run(st, true); }
BENCHMARK(BM_ServoEmulator10AxesModelEverySample)->Unit(benchmark::kMillisecond);

// What one evaluation of the plant's model costs (direct map, ∂φ/∂q, inertia, Newton–Euler).
void BM_ActuatorModel(benchmark::State& st) {
  const Trajectory& tr = trajectory();
  const kin::Dynamics dyn(*tr.robot);
  kin::Dynamics::ActuatorModel m;
  std::size_t k = 0;
  dyn.actuator_model(tr.commands[0].q, tr.commands[0].qd, 70, nullptr, m);
  for (auto _ : st) {
    const auto& c = tr.commands[k];
    benchmark::DoNotOptimize(dyn.actuator_model(c.q, c.qd, 70, &m.phi, m));
    if (++k == tr.commands.size()) k = 0;
  }
}
BENCHMARK(BM_ActuatorModel);

// The trajectory task's full feedforward for one set point.
void BM_FeedforwardFull(benchmark::State& st) {
  const Trajectory& tr = trajectory();
  const rt::Feedforward f(*tr.robot, rt::FeedforwardMode::Full);
  kin::Vec out;
  std::size_t k = 0;
  for (auto _ : st) {
    const auto& c = tr.commands[k];
    f.compute(c.q, c.qd, c.qdd, 70, out);
    benchmark::DoNotOptimize(out);
    if (++k == tr.commands.size()) k = 0;
  }
}
BENCHMARK(BM_FeedforwardFull);

}  // namespace

BENCHMARK_MAIN();
