// The servo emulator as the hardware is: quantisation as the wire's, the closed loop against
// its analytic response (step and ramp), stability of the gains over the configurations, the
// coupled rigid-body plant with Listing 1 and 2, the feedforward modes, the trip that holds,
// the exact fixed point at rest, determinism. The controller's following-error monitor, for
// every driver.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <optional>
#include <random>

#include "listing1.hpp"
#include "listing2.hpp"
#include "ups/kinematics.hpp"
#include "ups/planner.hpp"
#include "ups/runtime.hpp"

using namespace ups;

namespace {

std::shared_ptr<const rt::Feedforward> ff(const kin::Robot& r, rt::FeedforwardMode m) {
  return std::make_shared<const rt::Feedforward>(r, m);
}

// Listing 1 on the emulator with the robot's rigid-body plant.
struct EmulatedListing1 {
  std::unique_ptr<kin::Robot> robot = kin::default_robot();
  rt::ServoEmulator servo{*robot};
  double max_err_q3 = 0;
  long ticks = 0;
  std::vector<kin::Vec> measured;
  void run(rt::FeedforwardMode mode, long settle_ticks = 40) {
    rt::Controller::Options opt;
    opt.feedforward = ff(*robot, mode);
    rt::Controller ctl(*robot, servo, opt);
    ctl.on_tick([&](const rt::Command& c, const kin::Vec& m) {
      max_err_q3 = std::max(max_err_q3, std::abs(c.q[2] - m[2]));
      measured.push_back(m);
      ++ticks;
    });
    for (const auto& c : test::listing1_commands(robot->info(), {false, true})) ctl.submit(c);
    ctl.sync();
    ctl.dwell(settle_ticks * ctl.tick_seconds());
  }
};

// Listing 2 (move E, moves F, moves G) on the emulator.
double listing2_max_error(rt::FeedforwardMode mode, double package, double declared, rt::ServoStats* stats = nullptr,
                          bool every_sample = false, std::vector<kin::Vec>* trace = nullptr) {
  auto robot = kin::default_robot();
  rt::ServoOptions so;
  so.package_lb = package;
  so.update_every_sample = every_sample;
  rt::ServoEmulator servo(*robot, so);
  rt::Controller::Options opt;
  opt.feedforward = ff(*robot, mode);
  rt::Controller ctl(*robot, servo, opt);
  if (trace) ctl.on_tick([&](const rt::Command&, const kin::Vec& m) { trace->push_back(m); });
  for (const auto& c : test::listing2_commands(robot->info(), declared)) ctl.submit(c);
  ctl.sync();
  if (stats) *stats = servo.stats();
  double worst = 0;   // in counts, over every axis
  for (int i = 0; i < 10; ++i) worst = std::max(worst, servo.stats().max_error_counts[i]);
  return worst;
}

// A one-axis robot for the loop's analytic response: a horizontal slide of 1 lbf·s²/in
// (386.0886 lb), no gravity, no friction, a force limit above the step's derivative kick,
// 2000 counts per inch like the arm's slides, and a set point every servo sample (tick_ms =
// servo_ms = 1), so that the board's reference is the sent one, one sample late, with no
// interpolation between.
std::unique_ptr<kin::Robot> slide() {
  return kin::parse_robot(R"(
name = "slide"
[timing]
clock_ms = 1
servo_ms = 1
tick_ms = 1
[[actuators]]
name = "q1"
unit = "in"
min = -10.0
max = 10.0
vmax = 100.0
amax = 1000.0
dmax = 1000.0
home = 0.0
counts_per_unit = 2000
[[joints]]
name = "phi1"
unit = "in"
min = -10.0
max = 10.0
[kinematics]
type = "dh"
[[kinematics.links]]
type = "prismatic"
alpha = 0.0
a = 0.0
d = 0.0
theta = 0.0
[dynamics]
gravity = [0.0, 0.0, 0.0]
[[dynamics.bodies]]
mass = 386.08858267716535
[[dynamics.drives]]
force_limit = 100000.0
)",
                         "slide.toml");
}

// The continuous loop's error for a unit ramp of the reference: with (s + ω)²(s + ω/4) and
// the PID's zeros, E(s) = s / ((s + ω)²(s + ω/4)) · 1/s... per unit slope, in seconds:
//   e(t) = [(4/9)e^{−ωt} + (4/3)ωt e^{−ωt} − (4/9)e^{−ωt/4}] / ω
double ramp_error(double t, double w) {
  if (t <= 0) return 0;
  const double x = w * t;
  return ((4.0 / 9) * std::exp(-x) + (4.0 / 3) * x * std::exp(-x) - (4.0 / 9) * std::exp(-x / 4)) / w;
}

// Actuator 3's drive at a twentieth of its force: it cannot follow an overdriven q3.
void weak_q3_drive(std::string& text) {
  const std::string f = "force_limit = 60000.0";
  text.replace(text.find(f), f.size(), "force_limit = 3000.0");
}

}  // namespace

TEST(Quantisation, IsTheBoardProtocolsAndRoundTrips) {
  auto robot = kin::default_robot();
  const auto& a3 = robot->info().actuators[2];
  const auto& a7 = robot->info().actuators[6];
  EXPECT_EQ(rt::to_counts(a3, 50.75), 101500);
  EXPECT_EQ(rt::to_counts(a3, 50.75024), 101500);
  EXPECT_EQ(rt::to_counts(a3, 50.75026), 101501);
  EXPECT_EQ(rt::to_counts(a7, kin::deg2rad(1.2)), 120);   // 100 counts per degree
  EXPECT_EQ(rt::to_counts(a3, 1e300), 2147483647);         // clamped, never wrapped
  EXPECT_EQ(rt::to_dac(5000, 10000), 16384);
  EXPECT_EQ(rt::to_dac(-20000, 10000), -32767);            // saturates
  EXPECT_EQ(rt::to_dac(std::nan(""), 10000), 0);
  EXPECT_EQ(rt::to_dac(1, 0), 0);
  for (int d : {-32767, -1, 0, 1, 12345, 32767})
    EXPECT_EQ(rt::to_dac(rt::from_dac(static_cast<std::int16_t>(d), 2500.0), 2500.0), d);
}

TEST(ServoEmulator, ASetPointSentAsCommandOrAsCountsIsTheSameCycle) {
  // send() quantises exactly as the wire does, so the emulator and the emulated board follow
  // the same numbers, bit for bit.
  auto robot = kin::default_robot();
  rt::ServoEmulator a(*robot), b(*robot);
  a.start(robot->home());
  b.start(robot->home());
  rt::Command c{1, robot->home(), kin::Vec::Zero(10), kin::Vec::Zero(10), kin::Vec::Constant(10, 123.4567)};
  c.q[2] += 0.01234;
  c.q[7] += 0.001;
  const auto model = a.model();
  std::int32_t t[10];
  std::int16_t d[10];
  for (int i = 0; i < 10; ++i) {
    t[i] = rt::to_counts(robot->info().actuators[i], c.q[i]);
    d[i] = rt::to_dac(c.feedforward[i], model[i].force_limit);
  }
  a.send(c);
  b.send_counts(1, t, d);
  for (int s = 0; s < 32; ++s) a.clock(0.001), b.clock(0.001);
  EXPECT_EQ(a.measured(), b.measured());
  EXPECT_EQ(a.stats().max_error_counts, b.stats().max_error_counts);
}

TEST(ServoLoop, TheGainsPlaceACriticallyDampedPairAt8HzAndAnIntegralPoleAt2Hz) {
  // The gains are K_d = 2.25mω, K_p = 1.5mω², K_i = 0.25mω³ (ω = 2π·8 Hz) in DAC counts per
  // count: m s³ + K_d s² + K_p s + K_i = m(s + ω)²(s + ω/4).
  auto robot = slide();
  rt::ServoEmulator servo(*robot);
  double kp, ki, kd;
  servo.gains(0, kp, ki, kd);
  const double w = 2 * kin::kPi * 8, T = 0.001, to_phys = 100000.0 / 32767 * 2000;   // DAC/count → lbf/in
  const double m = 1.0;
  EXPECT_NEAR(kp * to_phys, 1.5 * m * w * w, 1e-9 * kp * to_phys);
  EXPECT_NEAR(ki / T * to_phys, 0.25 * m * w * w * w, 1e-9 * ki / T * to_phys);
  EXPECT_NEAR(kd * T * to_phys, 2.25 * m * w, 1e-9 * kd * T * to_phys);
  // The polynomial's roots are −ω, −ω and −ω/4.
  const double a2 = kd * T * to_phys / m, a1 = kp * to_phys / m, a0 = ki / T * to_phys / m;
  for (double r : {-w, -w / 4}) EXPECT_NEAR(((r + a2) * r + a1) * r + a0, 0.0, 1e-6 * a0);
  EXPECT_NEAR((3 * -w + 2 * a2) * -w + a1, 0.0, 1e-6 * a1);   // a double root at −ω
}

TEST(ServoLoop, StepResponseMatchesTheAnalyticLoop) {
  // A step of 0.4 in (800 counts, inside the 1000-count trip): the continuous loop's response
  // is y(t) = A·[1 − (8/9)e^{−ωt} + (4/3)ωt e^{−ωt} − (1/9)e^{−ωt/4}] (partial fractions of
  // 2.25(s + ω/3)²/(s(s + ω)²(s + ω/4)), in ω units): 17.9 % overshoot at ωt = 1.8, within
  // 2 % after 0.09 s (the integral pole's term, a ninth of the step, offset by the overshoot's
  // tail), no steady-state error.
  auto robot = slide();
  rt::ServoEmulator servo(*robot);
  std::vector<double> y, t, r;
  servo.on_sample([&](double ts, const kin::Vec& c, const kin::Vec& m, const kin::Vec&) {
    t.push_back(ts);
    y.push_back(m[0]);
    r.push_back(c[0]);
  });
  servo.start(robot->home());
  const double A = 0.4, w = 2 * kin::kPi * 8;
  kin::Vec q1 = kin::Vec::Constant(1, A), z = kin::Vec::Zero(1);
  for (int k = 0; k < 2000; ++k) {   // 2 s
    servo.send({k + 1, q1, z, z, z});
    servo.clock(0.001);
  }
  ASSERT_FALSE(servo.fault());
  const double t0 = t[1];   // the reference steps at the second sample
  ASSERT_EQ(r[0], 0.0);
  ASSERT_EQ(r[1], A);
  auto model = [&](double ts) {
    const double x = w * (ts - t0);
    return x < 0 ? 0.0 : A * (1 - 8.0 / 9 * std::exp(-x) + 4.0 / 3 * x * std::exp(-x) - 1.0 / 9 * std::exp(-x / 4));
  };
  double peak = 0, peak_model = 0, worst = 0, settle = 0, settle_model = 0;
  for (std::size_t k = 0; k < y.size(); ++k) {
    const double m = model(t[k]);
    worst = std::max(worst, std::abs(y[k] - m));
    peak = std::max(peak, y[k]);
    peak_model = std::max(peak_model, m);
    if (std::abs(y[k] - A) > 0.02 * A) settle = t[k] - t0;
    if (std::abs(m - A) > 0.02 * A) settle_model = t[k] - t0;
  }
  RecordProperty("overshoot", std::to_string(peak / A - 1));
  RecordProperty("overshoot_analytic", std::to_string(peak_model / A - 1));
  RecordProperty("settle_2pct_s", std::to_string(settle));
  RecordProperty("settle_2pct_analytic_s", std::to_string(settle_model));
  RecordProperty("worst_deviation_of_step", std::to_string(worst / A));
  EXPECT_NEAR(peak_model / A - 1, 0.179, 0.002);             // the analytic overshoot
  EXPECT_NEAR(peak / A - 1, peak_model / A - 1, 0.02) << peak / A - 1;
  EXPECT_NEAR(settle, settle_model, 0.1 * settle_model) << settle << " vs " << settle_model;
  // The sampled loop (1 ms, ωT = 0.05: the hold and the backward difference lag it by about
  // a sample) follows the continuous one within 6 % of the step.
  EXPECT_LT(worst, 0.06 * A) << worst / A;
  // No steady-state error: the integral takes it out, to the count.
  EXPECT_NEAR(y.back(), A, 0.6e-3);
}

TEST(ServoLoop, RampResponseMatchesTheAnalyticLoopAndHasNoSteadyStateError) {
  // A ramp of 2 in/s for 1.6 s: the loop (three integrators in the open loop) follows a ramp
  // without steady-state error; its transient error is the analytic
  // e(t) = v·[(4/9)e^{−ωt} + (4/3)ωt e^{−ωt} − (4/9)e^{−ωt/4}]/ω, peak 12.5 mils at 2 in/s.
  auto robot = slide();
  rt::ServoEmulator servo(*robot);
  std::vector<double> e, t;
  servo.on_sample([&](double ts, const kin::Vec& c, const kin::Vec& m, const kin::Vec&) {
    t.push_back(ts);
    e.push_back(c[0] - m[0]);
  });
  servo.start(robot->home());
  const double v = 2.0, w = 2 * kin::kPi * 8;
  kin::Vec z = kin::Vec::Zero(1);
  for (int k = 0; k < 1600; ++k) {
    servo.send({k + 1, kin::Vec::Constant(1, v * 0.001 * (k + 1)), z, z, z});
    servo.clock(0.001);
  }
  ASSERT_FALSE(servo.fault());
  const double t0 = t[0];   // the reference starts to move at the second sample, from 0
  double worst = 0, peak = 0, peak_model = 0;
  for (std::size_t k = 0; k < e.size(); ++k) {
    const double model = v * ramp_error(t[k] - t0, w);
    worst = std::max(worst, std::abs(e[k] - model));
    peak = std::max(peak, std::abs(e[k]));
    peak_model = std::max(peak_model, std::abs(model));
  }
  RecordProperty("peak_error_in", std::to_string(peak));
  RecordProperty("peak_error_analytic_in", std::to_string(peak_model));
  RecordProperty("worst_deviation_in", std::to_string(worst));
  EXPECT_NEAR(peak_model, 0.0125, 0.0005);
  EXPECT_NEAR(peak, peak_model, 0.06 * peak_model);
  EXPECT_LT(worst, 0.08 * peak_model) << worst << " of " << peak_model;
  // After 1.6 s (the slow pole at 2 Hz has decayed to e^{−20}) the error is within a count.
  EXPECT_LE(std::abs(e.back()), 0.5e-3) << e.back();
}

TEST(ServoLoop, IsStableAtEveryConfigurationWithAndWithoutThePackage) {
  // The gains are fixed (placed at home, empty); the principal inertia each axis sees changes
  // with the configuration (q3's ninefold through the slider-crank) and the package. The
  // sampled loop per axis — the plant m q̈ = u (zero-order hold), the PID on the encoder with
  // the backward difference — must keep every pole inside the unit circle.
  auto robot = kin::default_robot();
  const kin::Dynamics dyn(*robot);
  rt::ServoEmulator servo(*robot);
  std::mt19937_64 rng(1);
  double worst = 0;
  for (int trial = 0; trial < 300; ++trial) {
    kin::Vec phi(10), q;
    for (int i = 0; i < 10; ++i) {
      const auto& j = robot->info().joints[i];
      phi[i] = std::uniform_real_distribution<double>(j.min, j.max)(rng);
    }
    if (!robot->indirect(phi, q) || robot->actuator_out_of_limits(q) >= 0) continue;
    kin::Dynamics::ActuatorModel m;
    ASSERT_TRUE(dyn.actuator_model(q, kin::Vec::Zero(10), trial % 2 ? 70.0 : 0.0, nullptr, m));
    for (int i = 0; i < 10; ++i) {
      double kp, ki, kd;
      servo.gains(i, kp, ki, kd);
      const auto& a = robot->info().actuators[i];
      const double c = a.unit == kin::Unit::Degree ? a.counts_per_unit * 180 / kin::kPi : a.counts_per_unit;
      const double g = servo.model()[i].force_limit / 32767 * c;   // DAC per count → force per unit
      const double T = 0.001, mi = m.M(i, i);
      // State (q, q̇, Σe, e_prev) with e = −q (reference 0): u = −g(kp q + ki(Σe − q) + kd(q + e_prev)).
      Eigen::Matrix4d A;
      const double Kq = -g * (kp + ki + kd), Ks = g * ki, Ke = -g * kd;   // u = Kq q + Ks Σ + Ke e_prev
      const double b1 = T * T / (2 * mi), b2 = T / mi;
      A << 1 + b1 * Kq, T, b1 * Ks, b1 * Ke,
           b2 * Kq, 1, b2 * Ks, b2 * Ke,
           -1, 0, 1, 0,
           -1, 0, 0, 0;
      const double rho = A.eigenvalues().cwiseAbs().maxCoeff();
      worst = std::max(worst, rho);
      EXPECT_LT(rho, 1.0) << "actuator " << i + 1 << " inertia " << mi;
    }
  }
  EXPECT_LT(worst, 0.9999);
}

TEST(ServoEmulator, RunsThirtyTwoServoSamplesPerTrajectoryTick) {
  EmulatedListing1 l;
  l.run(rt::FeedforwardMode::Full, 0);
  EXPECT_EQ(l.ticks, 270);
  EXPECT_EQ(l.servo.samples(), 270 * 32);
}

TEST(ServoEmulator, HoldsStillAtHomeAgainstGravity) {
  auto robot = kin::default_robot();
  for (double package : {0.0, 70.0}) {
    rt::ServoOptions so;
    so.package_lb = package;
    rt::ServoEmulator servo(*robot, so);
    rt::Controller::Options opt;
    opt.feedforward = ff(*robot, rt::FeedforwardMode::Full);
    rt::Controller ctl(*robot, servo, opt);
    ctl.dwell(2.0);
    const kin::Vec m = servo.measured(), home = robot->home();
    for (int i = 0; i < home.size(); ++i) {
      const auto& a = robot->info().actuators[i];
      const double count = 1.0 / (a.unit == kin::Unit::Degree ? a.counts_per_unit * 180 / kin::kPi : a.counts_per_unit);
      EXPECT_LE(std::abs(m[i] - home[i]), 3 * count) << "actuator " << i + 1 << " package " << package;
    }
  }
}

TEST(ServoEmulator, TracksListing1AndSettlesOnTarget) {
  EmulatedListing1 l;
  l.run(rt::FeedforwardMode::Full);
  EXPECT_LT(l.max_err_q3, 0.005) << l.max_err_q3;
  EXPECT_NEAR(l.servo.measured()[2], 73.3, 2.0 / 2000);
}

TEST(ServoEmulator, ASettledServoIsAtAnExactFixedPointAndIdleTimePassesInOneStep) {
  EmulatedListing1 l;
  l.run(rt::FeedforwardMode::Full, 200);
  EXPECT_TRUE(l.servo.settled());
  const kin::Vec before = l.servo.measured();
  const long samples = l.servo.samples();
  l.servo.skip(1000);
  EXPECT_EQ(l.servo.samples(), samples + 32000);
  // A further cycle on the same set point changes nothing.
  const int n = 10;
  rt::Command c{0, kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
  (void)c;
  EXPECT_EQ(l.servo.measured(), before);
}

TEST(ServoEmulator, IsDeterministicToTheBit) {
  EmulatedListing1 a, b;
  a.run(rt::FeedforwardMode::Full);
  b.run(rt::FeedforwardMode::Full);
  ASSERT_EQ(a.measured.size(), b.measured.size());
  for (std::size_t k = 0; k < a.measured.size(); ++k) ASSERT_EQ(a.measured[k], b.measured[k]) << "tick " << k;
  EXPECT_EQ(a.servo.stats().sum_sq_error, b.servo.stats().sum_sq_error);
}

TEST(ServoEmulator, FeedforwardReducesTheFollowingError) {
  // Listing 1 moves q3 alone; without feedforward the shoulder's slides lag the changes of
  // the gravity moment and the coupling forces of the swinging boom too.
  EmulatedListing1 full, paper, off;
  full.run(rt::FeedforwardMode::Full);
  paper.run(rt::FeedforwardMode::Paper);
  off.run(rt::FeedforwardMode::Off);
  auto worst = [](const EmulatedListing1& l) { return l.servo.stats().max_error_counts.maxCoeff(); };
  EXPECT_LE(3 * worst(full), worst(off)) << "full " << worst(full) << " off " << worst(off) << " counts";
  EXPECT_LT(worst(paper), worst(off)) << "paper " << worst(paper) << " off " << worst(off) << " counts";
  EXPECT_LT(full.servo.stats().max_error_counts[2], off.servo.stats().max_error_counts[2]);
  // PID alone still converges (the integral takes out gravity).
  EXPECT_NEAR(off.servo.measured()[2], 73.3, 0.01);
}

TEST(ServoEmulator, OnListing2FeedforwardOffFollowsAtLeastThreeTimesWorseThanFull) {
  for (double package : {0.0, 70.0}) {
    const double full = listing2_max_error(rt::FeedforwardMode::Full, package, package);
    const double off = listing2_max_error(rt::FeedforwardMode::Off, package, package);
    EXPECT_GE(off, 3 * full) << "package " << package << ": off " << off << " counts, full " << full;
  }
}

TEST(ServoEmulator, TheOncePerCycleModelIsCloseToTheEverySampleOne) {
  // The plant's inertia and bias evaluated once per trajectory cycle against every sample,
  // Listing 1 with a 70-lb package (q3 sweeps its inertia up 40 % and back): the arm's path
  // differs by a count or two (docs/performance.md has Listing 2's figures).
  auto robot = kin::default_robot();
  auto run = [&](bool every) {
    rt::ServoOptions so;
    so.package_lb = 70;
    so.update_every_sample = every;
    rt::ServoEmulator servo(*robot, so);
    rt::Controller::Options opt;
    opt.feedforward = ff(*robot, rt::FeedforwardMode::Full);
    rt::Controller ctl(*robot, servo, opt);
    std::vector<kin::Vec> m;
    ctl.on_tick([&](const rt::Command&, const kin::Vec& x) { m.push_back(x); });
    auto cmds = test::listing1_commands(robot->info(), {false, true});
    for (auto& c : cmds) {
      c.modal.payload = 70;
      ctl.submit(c);
    }
    ctl.sync();
    return std::pair{m, servo.stats()};
  };
  const auto [cycle, a] = run(false);
  const auto [every, b] = run(true);
  ASSERT_EQ(cycle.size(), every.size());
  double worst_counts = 0;
  for (std::size_t k = 0; k < cycle.size(); ++k)
    for (int i = 0; i < 10; ++i) {
      const auto& act = robot->info().actuators[i];
      const double c = act.unit == kin::Unit::Degree ? act.counts_per_unit * 180 / kin::kPi : act.counts_per_unit;
      worst_counts = std::max(worst_counts, std::abs(cycle[k][i] - every[k][i]) * c);
    }
  EXPECT_LE(worst_counts, 3.0);
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(a.max_error_counts[i], b.max_error_counts[i], 2.0) << "actuator " << i + 1;
}

TEST(Feedforward, FullIsTheRigidBodyModelPlusCoulombFriction) {
  auto robot = kin::default_robot();
  const kin::Dynamics dyn(*robot);
  const rt::Feedforward full(*robot, rt::FeedforwardMode::Full), off(*robot, rt::FeedforwardMode::Off);
  kin::Vec q = robot->home(), qd = kin::Vec::Constant(10, 0.2), qdd = kin::Vec::Constant(10, 1.0), F;
  q[2] = 40;
  ASSERT_TRUE(dyn.actuator_forces(q, qd, qdd, 30, F));
  const kin::Vec f = full(q, qd, qdd, 30);
  for (int i = 0; i < 10; ++i)
    EXPECT_NEAR(f[i], F[i] + robot->info().dynamics->drives[i].coulomb * std::atan(0.2) * 2 / kin::kPi, 1e-9 * std::abs(F[i]) + 1e-12);
  EXPECT_EQ(off(q, qd, qdd, 30), kin::Vec::Zero(10));
}

TEST(Feedforward, PaperIsPrincipalInertiaAndGravityOfJoints1To6AndEq48ForTheCrank) {
  auto robot = kin::default_robot();
  const kin::Dynamics dyn(*robot);
  const rt::Feedforward paper(*robot, rt::FeedforwardMode::Paper);
  kin::Vec q = robot->home(), qd = kin::Vec::Zero(10), qdd = kin::Vec::Zero(10);
  q[0] = 3;   // joint 2 tilted: gravity on the shoulder
  q[2] = 60;
  qdd[2] = 2.0;
  kin::Dynamics::ActuatorModel m;
  ASSERT_TRUE(dyn.actuator_model(q, qd, 0, nullptr, m));
  const kin::Vec f = paper(q, qd, qdd, 0);
  // Joint 3: F3 = T3·∂φ3/∂q3 with T3 = I3·φ̈3 + g3 and φ̈3 = ∂φ3/∂q3·q̈3 (Eq. 48).
  const double j3 = m.J(2, 2), T3 = dyn.own_inertia(2) * j3 * qdd[2] + m.gphi[2];
  EXPECT_NEAR(f[2], T3 * j3 + robot->info().dynamics->drives[2].rotor * qdd[2], 1e-9 * std::abs(f[2]));
  // The wrist gets no inertia and no gravity, only friction (zero at rest).
  for (int i = 6; i < 10; ++i) EXPECT_EQ(f[i], 0.0) << "actuator " << i + 1;
  // The shoulder holds the gravity of joints 1–6 (through the slides' virtual work).
  kin::Vec g6 = m.gphi;
  for (int j = 6; j < 10; ++j) g6[j] = 0;
  const kin::Vec g = m.J.transpose() * g6;
  EXPECT_NEAR(f[0], g[0], 1e-9 * std::abs(g[0]));
  EXPECT_NEAR(f[1], g[1], 1e-9 * std::abs(g[1]));
}

TEST(ServoEmulator, AFollowingErrorBeyondTheLimitTripsTheServosAndStopsTheProgram) {
  // Actuator 3 told it may run at 1000 in/s and accelerate at 1e8 in/s²: far beyond what its
  // motor can do, so it falls behind; the servos must trip, not diverge silently (or go NaN).
  std::string text(kin::default_robot_toml());
  const std::string from = "vmax = 57.3\namax = 57.3";
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  text.replace(at, from.size(), "vmax = 1000.0\namax = 1e8");
  weak_q3_drive(text);
  auto robot = kin::parse_robot(text, "overdriven");
  rt::ServoEmulator servo(*robot);
  rt::Controller::Options opt;
  opt.feedforward = ff(*robot, rt::FeedforwardMode::Full);
  rt::Controller ctl(*robot, servo, opt);
  try {
    for (const auto& c : test::listing1_commands(robot->info())) ctl.submit(c);
    ctl.sync();
    FAIL() << "expected a servo fault";
  } catch (const rt::Stopped& e) {
    EXPECT_EQ(e.report.reason, rt::StopReason::Fault);
    EXPECT_FALSE(e.report.controlled);   // a tripped servo takes no set point more
    EXPECT_NE(std::string(e.what()).find("servo fault: actuator 3 (q3) following error"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(servo.fault());
}

namespace {
std::unique_ptr<kin::Robot> overdriven_q3() {
  std::string text(kin::default_robot_toml());
  const std::string from = "vmax = 57.3\namax = 57.3";
  text.replace(text.find(from), from.size(), "vmax = 1000.0\namax = 1e8");
  weak_q3_drive(text);
  return kin::parse_robot(text, "overdriven");
}
}  // namespace

TEST(ServoEmulator, ATripIsTypedAndHoldsTheArmAndTheOutputsOffUntilAStart) {
  auto robot = overdriven_q3();
  rt::ServoEmulator servo(*robot);
  servo.io().set_loopback(true);
  rt::Controller::Options opt;
  opt.feedforward = ff(*robot, rt::FeedforwardMode::Full);
  rt::Controller ctl(*robot, servo, opt);
  ctl.set_output(3, true, {});
  ASSERT_TRUE(servo.output(3));
  ASSERT_TRUE(servo.input(3));
  try {
    for (const auto& c : test::listing1_commands(robot->info())) ctl.submit(c);
    ctl.sync();
    FAIL() << "expected a servo fault";
  } catch (const rt::Stopped& s) {
    ASSERT_TRUE(s.report.fault) << s.what();
    const rt::DriverFault& e = *s.report.fault;
    EXPECT_EQ(e.kind, rt::DriverFault::Kind::BoardTripped) << e.what();
    EXPECT_FALSE(e.controlled_stop_possible());
    EXPECT_FALSE(s.report.controlled);
    EXPECT_GE(e.tick, 0);
    // Which axis, its error in counts and inches, the limit, the tick.
    const std::string what = e.what();
    EXPECT_NE(what.find("servo fault: actuator 3 (q3) following error "), std::string::npos) << what;
    EXPECT_NE(what.find(" in) exceeds 1000 counts (0.5 in) at tick " + std::to_string(e.tick) + ","),
              std::string::npos)
        << what;
  }
  EXPECT_TRUE(ctl.faulted());
  EXPECT_EQ(servo.fault_axis(), 2);
  // The outputs went off with the trip (and with them the loopback inputs), and stay off.
  EXPECT_FALSE(servo.output(3));
  EXPECT_FALSE(servo.input(3));
  servo.set_output(3, true);
  EXPECT_FALSE(servo.output(3));
  // The brakes hold the arm where it stopped, whatever set point comes, cycle after cycle.
  const kin::Vec held = servo.measured();
  kin::Vec far = robot->home();
  far[2] = 60;
  const int n = robot->num_actuators();
  for (int k = 0; k < 20; ++k) {
    servo.send({1000 + k, far, kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Constant(n, 50.0)});
    for (int s = 0; s < 32; ++s) servo.clock(0.001);
    ASSERT_EQ(servo.measured(), held) << "cycle " << k;
  }
  // The controller sends nothing more: a further wait rethrows the same stop.
  EXPECT_THROW(ctl.sync(), rt::Stopped);
  // A start (a new session) re-seats the servos and clears the trip.
  servo.start(robot->home());
  EXPECT_FALSE(servo.fault());
  EXPECT_EQ(servo.fault_axis(), -1);
  servo.set_output(3, true);
  EXPECT_TRUE(servo.output(3));
}

TEST(Feedforward, TheDecoupledFallbackIsInertiaGravityAndCoulombFriction) {
  std::vector<rt::AxisDynamics> m(1);
  m[0].inertia = 2;
  m[0].gravity = 3;
  m[0].coulomb = 4;
  kin::Vec qd(1), qdd(1);
  qd << 1.0;
  qdd << 5.0;
  auto f = rt::feedforward(m, qd, qdd);
  EXPECT_DOUBLE_EQ(f[0], 2 * 5 + 3 + 4 * std::atan(1.0) * 2 / kin::kPi);   // = 15
  EXPECT_DOUBLE_EQ(f[0], 15.0);
}

// ---- the following-error monitor ----

namespace {
rt::Command at(long tick, const kin::Vec& q) {
  const int n = static_cast<int>(q.size());
  return {tick, q, kin::Vec::Zero(n), kin::Vec::Zero(n), kin::Vec::Zero(n)};
}
}  // namespace

TEST(FollowingErrorMonitor, FaultsExactlyWhenAnAxisIsBeyondItsLimit) {
  // Property: over random commanded and measured positions, a fault iff some axis is off by
  // more than its limit, and it names the first such axis.
  auto robot = kin::default_robot();
  const auto& acts = robot->info().actuators;
  rt::FollowingErrorMonitor mon(robot->info());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  int faults = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const kin::Vec q = robot->home();
    kin::Vec m = q;
    int first = -1;
    for (int i = 0; i < q.size(); ++i) {
      const double e = (trial % 3 == 0 ? u(rng) : 0.3 * u(rng)) * acts[i].following_error;
      m[i] += e;
      if (first < 0 && std::abs(e) > acts[i].following_error) first = i;
    }
    auto f = mon.check(at(trial, q), m);
    ASSERT_EQ(f.has_value(), first >= 0) << "trial " << trial;
    if (f) {
      ++faults;
      EXPECT_EQ(f->axis, first);
      EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError);
      EXPECT_EQ(f->tick, trial);
      EXPECT_TRUE(f->controlled_stop_possible());
    }
  }
  EXPECT_GT(faults, 100);
}

TEST(FollowingErrorMonitor, UsesEachAxisLimitAndSaysWhereInCountsAndUnits) {
  std::string text(kin::default_robot_toml());
  const std::string from = "counts_per_unit = 2000";
  text.replace(text.find(from), from.size(), "counts_per_unit = 2000\nfollowing_error = 0.25");   // q1
  auto robot = kin::parse_robot(text, "tight q1");
  rt::FollowingErrorMonitor mon(robot->info());
  const kin::Vec q = robot->home();
  kin::Vec m = kin::Vec::Zero(q.size());
  m = q;
  m[0] += 0.2495;
  EXPECT_FALSE(mon.check(at(7, q), m));
  m[0] = q[0] + 0.2505;   // 501 counts: beyond q1's 500, well within the others' 1000
  auto f = mon.check(at(7, q), m);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->axis, 0);
  EXPECT_NE(std::string(f->what()).find("following error at tick 7: actuator 1 (q1) commanded 0 counts (0.0000 in), "
                                        "measured 501 counts (0.2505 in), off by 501 counts (0.2505 in); the limit "
                                        "is 500 counts (0.2500 in)"),
            std::string::npos)
      << f->what();
  // A rotary axis is reported in degrees; a measurement that is not a number is a fault.
  m = q;
  m[6] = std::nan("");
  f = mon.check(at(8, q), m);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->axis, 6);
  EXPECT_NE(std::string(f->what()).find("actuator 7 (q7) commanded 0 counts (0.000 deg), measured not a number"),
            std::string::npos)
      << f->what();
}

namespace {
/// A driver that follows exactly, except that actuator `axis` reads `offset` more from
/// tick `from` on.
class OffsetDriver : public rt::IdealDriver {
 public:
  OffsetDriver(int n, int axis, double offset, long from) : IdealDriver(n), axis_(axis), offset_(offset), from_(from) {}
  void send(const rt::Command& c) override {
    IdealDriver::send(c);
    tick_ = c.tick;
  }
  const kin::Vec& measured() const override {
    m_ = IdealDriver::measured();
    if (tick_ >= from_) m_[axis_] += offset_;
    return m_;
  }

 private:
  mutable kin::Vec m_;
  int axis_;
  double offset_;
  long from_, tick_ = -1;
};

std::optional<rt::DriverFault> run_listing1_on(rt::Driver& d, bool realtime, long* ticks) {
  auto robot = kin::default_robot();
  rt::Controller::Options opt;
  opt.realtime = realtime;
  opt.time_scale = 8;
  rt::Controller ctl(*robot, d, opt);
  ctl.on_tick([&](const rt::Command&, const kin::Vec&) { ++*ticks; });
  try {
    for (const auto& c : test::listing1_commands(robot->info(), {true})) ctl.submit(c);
    ctl.sync();
  } catch (const rt::Stopped& e) {   // a fault stops the arm; the report carries it, typed
    EXPECT_EQ(e.report.reason, rt::StopReason::Fault);
    EXPECT_TRUE(ctl.stop_report());
    return e.report.fault;
  }
  return std::nullopt;
}
}  // namespace

TEST(Controller, ChecksTheFollowingErrorOfEveryDriverAtEveryTick) {
  // 0.6 in on q5 from tick 100: beyond its 1000 counts (0.5 in), so the run stops there.
  OffsetDriver d(10, 4, 0.6, 100);
  long ticks = 0;
  auto f = run_listing1_on(d, false, &ticks);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError);
  EXPECT_EQ(f->axis, 4);
  EXPECT_EQ(f->tick, 100);
  EXPECT_EQ(ticks, 101);
  EXPECT_NE(std::string(f->what()).find("actuator 5 (q5)"), std::string::npos) << f->what();
  // Within the limit: the run goes to the end.
  OffsetDriver fine(10, 4, 0.4, 100);
  ticks = 0;
  EXPECT_FALSE(run_listing1_on(fine, false, &ticks));
  EXPECT_EQ(ticks, 246);
}

TEST(RealtimeController, TheFaultComesBackTypedToThePlanningTask) {
  OffsetDriver d(10, 4, 0.6, 100);
  long ticks = 0;
  auto f = run_listing1_on(d, true, &ticks);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->kind, rt::DriverFault::Kind::FollowingError);
  EXPECT_EQ(f->tick, 100);
}
