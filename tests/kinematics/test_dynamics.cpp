// The rigid-body dynamics (kin::Dynamics) and the direct map's rates: the recursion against
// hand-computable configurations and against finite differences of the kinetic and potential
// energy (the Lagrangian), the virtual-work map (Eq. 48) against finite differences of the
// direct map, the description's [dynamics] checks, and no allocation.
#include <gtest/gtest.h>

#include <random>

#include "common.hpp"

namespace kt {
long alloc_count();
}

using namespace kt;

namespace {

const Robot& robot() {
  static std::unique_ptr<Robot> r = default_robot();
  return *r;
}
const Dynamics& dyn() {
  static Dynamics d(robot());
  return d;
}

// A random actuator vector whose direct map succeeds and stays inside the joint limits.
Vec random_q(std::mt19937_64& rng) {
  for (;;) {
    Vec phi = random_joints(robot(), rng, 0.05);
    Vec q;
    if (!robot().indirect(phi, q) || robot().actuator_out_of_limits(q) >= 0) continue;
    return q;
  }
}
Vec random_rates(std::mt19937_64& rng, int n, double scale = 1.0) {
  Vec v(n);
  for (int i = 0; i < n; ++i) v[i] = std::uniform_real_distribution<double>(-scale, scale)(rng);
  return v;
}
double total_lb() {
  double m = 0;
  for (const auto& b : dyn().spec().bodies) m += b.mass * kGravityInches;
  return m;
}
// The weight of a mass in lb, in lbf, under the description's gravity.
double weight(double lb) { return lb * dyn().spec().gravity.norm() / kGravityInches; }

}  // namespace

TEST(DirectRates, MatchFiniteDifferencesOfTheDirectMap) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 40; ++trial) {
    const Vec q = random_q(rng);
    Vec qd = random_rates(rng, 10);
    Vec phi;
    ASSERT_TRUE(robot().direct(q, phi));
    Matrix J;
    Vec a;
    ASSERT_TRUE(robot().direct_rates(q, phi, qd, J, a));
    for (int k = 0; k < 10; ++k) {
      const double h = 1e-6;
      Vec qp = q, qm = q, pp, pm;
      qp[k] += h;
      qm[k] -= h;
      ASSERT_TRUE(robot().direct(qp, pp, &phi));
      ASSERT_TRUE(robot().direct(qm, pm, &phi));
      const Vec col = (pp - pm) / (2 * h);
      for (int i = 0; i < 10; ++i) EXPECT_NEAR(J(i, k), col[i], 1e-6 * (1 + std::abs(col[i]))) << "dphi" << i + 1 << "/dq" << k + 1;
    }
    // J̇q̇: the second derivative of φ along the line q + t q̇ at t = 0 (h large enough that
    // the wrist's Newton tolerance, 1e-12 rad, is below the difference's resolution).
    const double h = 2e-3;
    Vec pp, pm;
    ASSERT_TRUE(robot().direct(q + h * qd, pp, &phi));
    ASSERT_TRUE(robot().direct(q - h * qd, pm, &phi));
    const Vec second = (pp - 2 * phi + pm) / (h * h);
    for (int i = 0; i < 10; ++i) EXPECT_NEAR(a[i], second[i], 1e-5 * (1 + std::abs(second[i]))) << "phi" << i + 1;
  }
}

TEST(DirectRates, TheSliderCranksFactorOfEq48VariesNineFoldOverTheStroke) {
  // ∂φ3/∂q3 = q3 / (|F||P0| sin β): 0.0298 rad/in at home (q3 = 4.6 in), 0.2694 at Listing
  // 1's 73.3 in (φ3 = 90°).
  Vec q = robot().home(), phi;
  Matrix J;
  Vec a;
  for (auto [q3, expect] : {std::pair{4.6, 0.0298}, std::pair{73.3, 0.2694}}) {
    q[2] = q3;
    ASSERT_TRUE(robot().direct(q, phi));
    ASSERT_TRUE(robot().direct_rates(q, phi, Vec::Zero(10), J, a));
    EXPECT_NEAR(J(2, 2), expect, 5e-5) << "q3 = " << q3;
    for (int i = 0; i < 10; ++i) {
      if (i != 2) {
        EXPECT_EQ(J(i, 2), 0.0) << "only phi3 depends on q3";
      }
    }
  }
}

TEST(Dynamics, GravityOfHandComputableConfigurations) {
  // Joint 2 level (q1 = q2): φ1 lifts everything, so g1 is the whole weight in lbf; joint 3
  // turns about the vertical and the telescope slides horizontally, so gravity loads neither;
  // joint 2 carries Σ m·x of the bodies beyond it (x: horizontal distance from its axis).
  Vec q = robot().home(), phi;
  ASSERT_TRUE(robot().direct(q, phi));
  for (double payload : {0.0, 70.0}) {
    Vec g;
    dyn().joint_gravity(phi, payload, g);
    EXPECT_NEAR(g[0], weight(total_lb() + payload), 1e-9 * total_lb());
    for (int i : {2, 3, 4, 5}) EXPECT_NEAR(g[i], 0.0, 1e-9 * total_lb()) << "joint " << i + 1;
  }
  // Payload alone: at the TCP, so joint 2 (axis along y through the origin) carries its
  // weight times the TCP's x, and joint 1 its weight.
  Vec g0, g70;
  dyn().joint_gravity(phi, 0, g0);
  dyn().joint_gravity(phi, 70, g70);
  const double x_tcp = robot().forward(phi).translation().x();
  EXPECT_NEAR(g70[0] - g0[0], weight(70.0), 1e-9);
  EXPECT_NEAR(std::abs(g70[1] - g0[1]), weight(70.0) * x_tcp, 1e-9 * 70 * x_tcp);
}

TEST(Dynamics, GravityIsTheGradientOfThePotentialEnergy) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec phi = random_joints(robot(), rng, 0.05);
    const double payload = trial % 2 ? 70.0 : 0.0;
    Vec g, tau;
    dyn().joint_gravity(phi, payload, g);
    // The recursion at rest is gravity too.
    dyn().joint_torques(phi, Vec::Zero(10), Vec::Zero(10), payload, tau);
    for (int i = 0; i < 10; ++i) {
      const double h = 1e-5;
      Vec pp = phi, pm = phi;
      pp[i] += h;
      pm[i] -= h;
      const double dV = (dyn().potential_energy(pp, payload) - dyn().potential_energy(pm, payload)) / (2 * h);
      EXPECT_NEAR(g[i], dV, 1e-6 * (1 + std::abs(dV)) + 1e-4) << "joint " << i + 1;
      EXPECT_NEAR(tau[i], g[i], 1e-9 * (1 + std::abs(g[i])) + 1e-8) << "joint " << i + 1;
    }
  }
}

TEST(Dynamics, TheInertiaMatrixIsTheHessianOfTheKineticEnergy) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 10; ++trial) {
    const Vec phi = random_joints(robot(), rng, 0.05);
    const double payload = trial % 2 ? 70.0 : 0.0;
    Matrix M;
    dyn().joint_inertia(phi, payload, M);
    // T is quadratic in φ̇: M_ii = 2T(e_i), M_ij = T(e_i + e_j) − T(e_i) − T(e_j).
    auto T = [&](int i, int j) {
      Vec v = Vec::Zero(10);
      v[i] += 1;
      if (j >= 0) v[j] += 1;
      return dyn().kinetic_energy(phi, v, payload);
    };
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j <= i; ++j) {
        const double expect = i == j ? 2 * T(i, -1) : T(i, j) - T(i, -1) - T(j, -1);
        const double scale = std::sqrt(std::abs(M(i, i) * M(j, j)));
        EXPECT_NEAR(M(i, j), expect, 1e-6 * scale + 1e-9) << "M(" << i + 1 << "," << j + 1 << ")";
        EXPECT_EQ(M(i, j), M(j, i));
      }
    EXPECT_EQ(Eigen::LLT<Matrix>(M).info(), Eigen::Success) << "positive definite";
    // The principal inertia of the prismatic joint 1 is the whole mass.
    EXPECT_NEAR(M(0, 0), (total_lb() + payload) / kGravityInches, 1e-9);
  }
}

TEST(Dynamics, NewtonEulerIsLagrangesEquation) {
  // τ = d/dt(∂T/∂φ̇) − ∂T/∂φ + ∂V/∂φ = M φ̈ + Ṁ φ̇ − ∂T/∂φ + g, each term by finite
  // differences of the energies and of M along the motion.
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 10; ++trial) {
    const Vec phi = random_joints(robot(), rng, 0.05);
    const Vec phid = random_rates(rng, 10, 0.8), phidd = random_rates(rng, 10, 2.0);
    const double payload = trial % 2 ? 70.0 : 0.0;
    Vec tau, g;
    dyn().joint_torques(phi, phid, phidd, payload, tau);
    dyn().joint_gravity(phi, payload, g);
    Matrix M, Mp, Mm;
    dyn().joint_inertia(phi, payload, M);
    const double h = 1e-5;
    dyn().joint_inertia(phi + h * phid, payload, Mp);
    dyn().joint_inertia(phi - h * phid, payload, Mm);
    const Vec Mdot_phid = (Mp - Mm) / (2 * h) * phid;
    Vec dT(10);
    for (int i = 0; i < 10; ++i) {
      Vec pp = phi, pm = phi;
      pp[i] += h;
      pm[i] -= h;
      Matrix A, B;
      dyn().joint_inertia(pp, payload, A);
      dyn().joint_inertia(pm, payload, B);
      dT[i] = 0.5 * phid.dot((A - B) / (2 * h) * phid);
    }
    const Vec lagrange = M * phidd + Mdot_phid - dT + g;
    for (int i = 0; i < 10; ++i)
      EXPECT_NEAR(tau[i], lagrange[i], 1e-5 * (1 + std::abs(lagrange[i]))) << "joint " << i + 1 << " trial " << trial;
  }
}

TEST(Dynamics, ActuatorForcesDoTheJointTorquesVirtualWork) {
  // Fᵀδq = τᵀδφ for δφ = direct(q + δq) − direct(q) (Eq. 48 and its kin for the shoulder and
  // the wrist); F3 = T3·∂φ3/∂q3 exactly.
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Vec q = random_q(rng);
    const Vec qd = random_rates(rng, 10, 0.5), qdd = random_rates(rng, 10, 2.0);
    const double payload = trial % 2 ? 70.0 : 0.0;
    Vec F;
    ASSERT_TRUE(dyn().actuator_forces(q, qd, qdd, payload, F));
    Dynamics::ActuatorModel m;
    ASSERT_TRUE(dyn().actuator_model(q, qd, payload, nullptr, m));
    // F = M_q q̈ + b_q.
    const Vec F2 = m.M * qdd + m.bias;
    for (int i = 0; i < 10; ++i) EXPECT_NEAR(F[i], F2[i], 1e-9 * (1 + std::abs(F[i]))) << "actuator " << i + 1;
    // The joint torques of the same motion.
    Matrix J;
    Vec a;
    ASSERT_TRUE(robot().direct_rates(q, m.phi, qd, J, a));
    Vec tau;
    dyn().joint_torques(m.phi, J * qd, J * qdd + a, payload, tau);
    EXPECT_NEAR(F[2] - dyn().spec().drives[2].rotor * qdd[2], tau[2] * J(2, 2), 1e-9 * (1 + std::abs(F[2])));
    for (int k = 0; k < 10; ++k) {
      const double h = 1e-6;
      Vec qp = q, qm = q, pp, pm;
      qp[k] += h;
      qm[k] -= h;
      ASSERT_TRUE(robot().direct(qp, pp, &m.phi));
      ASSERT_TRUE(robot().direct(qm, pm, &m.phi));
      const double work_joints = tau.dot(pp - pm) / (2 * h);
      const double work_actuator = F[k] - dyn().spec().drives[k].rotor * qdd[k];
      EXPECT_NEAR(work_actuator, work_joints, 1e-5 * (1 + std::abs(work_joints))) << "actuator " << k + 1;
    }
  }
}

TEST(Dynamics, AllocatesNothing) {
  Vec q = robot().home(), qd = Vec::Constant(10, 0.1), qdd = Vec::Constant(10, 0.5), F;
  Dynamics::ActuatorModel m;
  ASSERT_TRUE(dyn().actuator_model(q, qd, 70, nullptr, m));
  const long before = alloc_count();
  for (int k = 0; k < 10; ++k) {
    ASSERT_TRUE(dyn().actuator_model(q, qd, 70, &m.phi, m));
    ASSERT_TRUE(dyn().actuator_forces(q, qd, qdd, 70, F, &m.phi));
  }
  EXPECT_EQ(alloc_count() - before, 0);
}

TEST(Dynamics, TheDescriptionsNumbersAreCheckedAndNamed) {
  const std::string base(default_robot_toml());
  auto error_of = [&](const std::string& from, const std::string& to) -> std::string {
    std::string text = base;
    const auto at = text.find(from);
    if (at == std::string::npos) return "pattern not found: " + from;
    text.replace(at, from.size(), to);
    try {
      parse_robot(text, "r.toml");
    } catch (const DescriptionError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(error_of("mass = 100.0\ncom = [35.0", "mass = -1.0\ncom = [35.0").find("r.toml: dynamics.bodies[2].mass: expected a mass"),
            std::string::npos);
  EXPECT_NE(error_of("mass = 100.0\ncom = [35.0", "mass = nan\ncom = [35.0").find("dynamics.bodies[2].mass: expected a finite number"),
            std::string::npos);
  EXPECT_NE(error_of("inertia = [500.0, 41700.0, 41700.0]", "inertia = [90000.0, 41700.0, 41700.0]")
                .find("dynamics.bodies[2].inertia: expected principal moments each at most the sum"),
            std::string::npos);
  EXPECT_NE(error_of("payload_max = 70.0", "payload_max = 1e9").find("dynamics.payload_max: expected a mass in [0, 10000] lb"),
            std::string::npos);
  EXPECT_NE(error_of("rotor = 58000.0\ncoulomb = 150.0", "rotor = 58000.0\ncoulomb = 1e6")
                .find("dynamics.drives[3].coulomb: expected a friction force in [0, force_limit]"),
            std::string::npos);
  EXPECT_NE(error_of("force_limit = 60000.0", "force_limit = 0.0").find("dynamics.drives[3].force_limit: expected a force"),
            std::string::npos);
  EXPECT_NE(error_of("viscous = 5.0\nforce_limit = 60000.0", "viscous = 5.0\nforce_limit = 60000.0\nstiction = 1")
                .find("dynamics.drives[3].stiction: unknown key"),
            std::string::npos);
  EXPECT_NE(error_of("gravity = [0.0, 0.0, -386.0886]", "gravity = [0.0, inf, -386.0886]").find("dynamics.gravity: expected"),
            std::string::npos);
  // One body per joint.
  const auto last = base.rfind("[[dynamics.bodies]]");
  const auto drives = base.find("[[dynamics.drives]]");
  std::string fewer = base;
  fewer.erase(last, drives - last);
  try {
    parse_robot(fewer, "r.toml");
    FAIL() << "expected an error";
  } catch (const DescriptionError& e) {
    EXPECT_NE(std::string(e.what()).find("dynamics.bodies: expected 10 [[dynamics.bodies]] tables (one per joint), found 9"),
              std::string::npos)
        << e.what();
  }
}
