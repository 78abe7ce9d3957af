// The rigid-body dynamics of the effective chain (recursive Newton–Euler, composite rigid
// bodies) and their image in actuator space by virtual work. The laws are stated in
// ups/kinematics.hpp above class Dynamics.
//
// Why our own recursion and not a library: Debian packages Pinocchio and RBDL only in part
// (no RBDL; Pinocchio's Debian package drags in its Python and URDF stack) and orocos-kdl,
// whose chain dynamics (ChainIdSolver_RNE, ChainDynParam) would fit, works in standard D-H
// segments and allocates KDL::JntArray per call. The effective chain here is the paper's
// modified D-H (Table 1), and the servo emulator evaluates the model once per trajectory
// cycle inside a 0.2 µs-per-sample budget: a 150-line recursion over the same DhLink walk the
// kinematics already use, with inline storage and no allocation, is the better fit.
#include <algorithm>
#include <array>
#include <cmath>

#include "chain.hpp"
#include "ups/kinematics.hpp"

namespace ups::kin {

namespace {
using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;

// (dᵀd)·I − d·dᵀ: the parallel-axis term of a unit mass at offset d.
M3 shift(const V3& d) { return d.squaredNorm() * M3::Identity() - d * d.transpose(); }
}  // namespace

// The chain's frames at φ, in the base frame, with each body's mass, centre and inertia there
// (the payload merged into the last body).
struct Dynamics::Frames {
  int n = 0;
  std::array<M3, kMaxAxes> R;
  std::array<V3, kMaxAxes> O, z, c;
  std::array<M3, kMaxAxes> I;
  std::array<double, kMaxAxes> m;
};

Dynamics::Dynamics(const Robot& robot) : robot_(&robot), chain_(robot.chain()) {
  const auto& info = robot.info();
  if (!info.dynamics) throw DescriptionError(info.source + ": dynamics: the description has no [dynamics] table");
  if (chain_.empty() || static_cast<int>(chain_.size()) != robot.num_joints())
    throw DescriptionError(info.source + ": dynamics: the model has no chain of effective joints");
  spec_ = *info.dynamics;
  if (static_cast<int>(spec_.bodies.size()) != robot.num_joints() ||
      static_cast<int>(spec_.drives.size()) != robot.num_actuators())
    throw DescriptionError(info.source + ": dynamics: one body per joint and one drive per actuator expected");
  // Gravity, from the world frame into the base frame in which the chain is walked.
  spec_.gravity = info.base.linear().transpose() * spec_.gravity;
}

void Dynamics::frames(const Vec& phi, double payload_lb, Frames& f) const {
  const int n = static_cast<int>(chain_.size());
  f.n = n;
  M3 R = M3::Identity();
  V3 p = V3::Zero();
  for (int i = 0; i < n; ++i) {
    const auto& row = chain_[i];
    detail::DhLink L{row.alpha, row.a, row.d, row.theta, row.prismatic};
    L.prepare();
    detail::apply_link(L, phi[i], R, p);
    f.R[i] = R;
    f.O[i] = p;
    f.z[i] = R.col(2);
    const BodySpec& b = spec_.bodies[i];
    f.m[i] = b.mass;
    f.c[i] = p + R * b.com;
    f.I[i] = R * b.inertia.asDiagonal() * R.transpose();
  }
  if (payload_lb > 0) {
    // A point mass at the TCP with a uniform box's inertia (tool-frame axes), merged into the
    // last body (parallel axes).
    const Pose& tool = robot_->info().tool;
    const int l = n - 1;
    const double mp = payload_lb / kGravityInches;
    const V3 cp = f.O[l] + f.R[l] * tool.translation();
    const M3 Rt = f.R[l] * tool.linear();
    const V3 s = spec_.payload_size.cwiseProduct(spec_.payload_size);
    const V3 box(mp / 12 * (s.y() + s.z()), mp / 12 * (s.x() + s.z()), mp / 12 * (s.x() + s.y()));
    const double m = f.m[l] + mp;
    const V3 c = (f.m[l] * f.c[l] + mp * cp) / m;
    f.I[l] = f.I[l] + f.m[l] * shift(f.c[l] - c) + Rt * box.asDiagonal() * Rt.transpose() + mp * shift(cp - c);
    f.c[l] = c;
    f.m[l] = m;
  }
}

void Dynamics::joint_torques(const Vec& phi, const Vec& phid, const Vec& phidd, double payload_lb, Vec& tau,
                             bool with_gravity) const {
  Frames f;
  frames(phi, payload_lb, f);
  torques(f, phid, phidd, with_gravity, tau);
}

void Dynamics::torques(const Frames& f, const Vec& phid, const Vec& phidd, bool with_gravity, Vec& tau) const {
  const int n = f.n;
  std::array<V3, kMaxAxes> F, N;
  V3 w = V3::Zero(), al = V3::Zero(), a = with_gravity ? V3(-spec_.gravity) : V3::Zero();
  V3 prev = V3::Zero();
  for (int i = 0; i < n; ++i) {
    const V3 r = f.O[i] - prev;
    const V3& z = f.z[i];
    a += al.cross(r) + w.cross(w.cross(r));
    if (chain_[i].prismatic) {
      a += 2 * w.cross(phid[i] * z) + phidd[i] * z;
    } else {
      al += phidd[i] * z + w.cross(phid[i] * z);
      w += phid[i] * z;
    }
    const V3 pc = f.c[i] - f.O[i];
    const V3 ac = a + al.cross(pc) + w.cross(w.cross(pc));
    F[i] = f.m[i] * ac;
    N[i] = f.I[i] * al + w.cross(f.I[i] * w);
    prev = f.O[i];
  }
  tau.resize(n);
  V3 fo = V3::Zero(), no = V3::Zero();
  for (int i = n - 1; i >= 0; --i) {
    const V3 pc = f.c[i] - f.O[i];
    const V3 rn = i + 1 < n ? V3(f.O[i + 1] - f.O[i]) : V3::Zero();
    no = N[i] + no + pc.cross(F[i]) + rn.cross(fo);
    fo = F[i] + fo;
    tau[i] = chain_[i].prismatic ? f.z[i].dot(fo) : f.z[i].dot(no);
  }
}

namespace {
// Composite bodies i..n: mass, centre, inertia about the centre.
template <class Frames>
void composite(const Frames& f, std::array<double, kMaxAxes>& Mc, std::array<V3, kMaxAxes>& Cc,
               std::array<M3, kMaxAxes>& Ic) {
  const int n = f.n;
  Mc[n - 1] = f.m[n - 1];
  Cc[n - 1] = f.c[n - 1];
  Ic[n - 1] = f.I[n - 1];
  for (int i = n - 2; i >= 0; --i) {
    const double m = f.m[i] + Mc[i + 1];
    const V3 c = m > 0 ? V3((f.m[i] * f.c[i] + Mc[i + 1] * Cc[i + 1]) / m) : f.O[i];
    Ic[i] = f.I[i] + f.m[i] * shift(f.c[i] - c) + Ic[i + 1] + Mc[i + 1] * shift(Cc[i + 1] - c);
    Mc[i] = m;
    Cc[i] = c;
  }
}
}  // namespace

void Dynamics::inertia_and_gravity(const Frames& f, Matrix* M, Vec* g) const {
  std::array<double, kMaxAxes> Mc;
  std::array<V3, kMaxAxes> Cc;
  std::array<M3, kMaxAxes> Ic;
  composite(f, Mc, Cc, Ic);
  const int n = f.n;
  if (g) {
    g->resize(n);
    for (int i = 0; i < n; ++i) {
      const V3 force = Mc[i] * spec_.gravity;
      (*g)[i] = chain_[i].prismatic ? -f.z[i].dot(force) : -f.z[i].dot((Cc[i] - f.O[i]).cross(force));
    }
  }
  if (!M) return;
  M->resize(n, n);
  for (int j = 0; j < n; ++j) {
    V3 force, moment;   // the wrench of a unit φ̈_j on bodies j..n; moment about C_j
    if (chain_[j].prismatic) {
      force = Mc[j] * f.z[j];
      moment.setZero();
    } else {
      force = Mc[j] * f.z[j].cross(Cc[j] - f.O[j]);
      moment = Ic[j] * f.z[j];
    }
    for (int i = 0; i <= j; ++i) {
      const double v = chain_[i].prismatic ? f.z[i].dot(force) : f.z[i].dot(moment + (Cc[j] - f.O[i]).cross(force));
      (*M)(i, j) = v;
      (*M)(j, i) = v;
    }
  }
}

void Dynamics::joint_gravity(const Vec& phi, double payload_lb, Vec& g) const {
  Frames f;
  frames(phi, payload_lb, f);
  inertia_and_gravity(f, nullptr, &g);
}

void Dynamics::joint_inertia(const Vec& phi, double payload_lb, Matrix& M) const {
  Frames f;
  frames(phi, payload_lb, f);
  inertia_and_gravity(f, &M, nullptr);
}

double Dynamics::potential_energy(const Vec& phi, double payload_lb) const {
  Frames f;
  frames(phi, payload_lb, f);
  double v = 0;
  for (int i = 0; i < f.n; ++i) v -= f.m[i] * spec_.gravity.dot(f.c[i]);
  return v;
}

double Dynamics::kinetic_energy(const Vec& phi, const Vec& phid, double payload_lb) const {
  // Velocities by central differences of the bodies' poses along φ̇ (h small: the poses are
  // smooth, the error O(h²)).
  constexpr double h = 1e-6;
  Frames f0, fp, fm;
  frames(phi, payload_lb, f0);
  const Vec pp = phi + h * phid, pm = phi - h * phid;
  frames(pp, payload_lb, fp);
  frames(pm, payload_lb, fm);
  double t = 0;
  for (int i = 0; i < f0.n; ++i) {
    const V3 v = (fp.c[i] - fm.c[i]) / (2 * h);
    const M3 W = (fp.R[i] - fm.R[i]) / (2 * h) * f0.R[i].transpose();   // Ṙ Rᵀ = [ω]×
    const V3 w(0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
    t += 0.5 * (f0.m[i] * v.squaredNorm() + w.dot(f0.I[i] * w));
  }
  return t;
}

double Dynamics::own_inertia(int j) const {
  const BodySpec& b = spec_.bodies[j];
  if (chain_[j].prismatic) return b.mass;
  // About joint j's axis (z of frame j) through O_j: I_zz + m (x² + y²) of the centre.
  return b.inertia.z() + b.mass * (b.com.x() * b.com.x() + b.com.y() * b.com.y());
}

namespace {
// Jᵀ·A·J for a J with few entries per column (the direct map's: at most 3), skipping zeros.
void sandwich(const Matrix& J, const Matrix& A, Matrix& out) {
  const int nj = static_cast<int>(J.rows()), na = static_cast<int>(J.cols());
  Matrix AJ(nj, na);
  AJ.setZero();
  for (int b = 0; b < na; ++b)
    for (int j = 0; j < nj; ++j)
      if (const double v = J(j, b); v != 0) AJ.col(b) += v * A.col(j);
  out.resize(na, na);
  out.setZero();
  for (int a = 0; a < na; ++a)
    for (int i = 0; i < nj; ++i)
      if (const double v = J(i, a); v != 0) out.row(a) += v * AJ.row(i);
}
}  // namespace

KinResult Dynamics::actuator_model(const Vec& q, const Vec& qd, double payload_lb, const Vec* phi_seed,
                                   ActuatorModel& out) const {
  const int na = robot_->num_actuators();
  KinResult r = robot_->direct(q, out.phi, phi_seed);
  if (!r) return r;
  Vec a;
  r = robot_->direct_rates(q, out.phi, qd, out.J, a);
  if (!r) return r;
  // One walk of the chain for the inertia, gravity and the velocity terms.
  Frames f;
  frames(out.phi, payload_lb, f);
  inertia_and_gravity(f, &out.Mphi, &out.gphi);
  const Vec phid = out.J * qd;
  Vec tau;
  torques(f, phid, a, true, tau);
  sandwich(out.J, out.Mphi, out.M);
  for (int i = 0; i < na; ++i) out.M(i, i) += spec_.drives[i].rotor;
  out.bias.noalias() = out.J.transpose() * tau;
  out.gravity.noalias() = out.J.transpose() * out.gphi;
  return {};
}

KinResult Dynamics::actuator_forces(const Vec& q, const Vec& qd, const Vec& qdd, double payload_lb, Vec& F,
                                    const Vec* phi_seed) const {
  const int na = robot_->num_actuators();
  Vec phi, a;
  Matrix J;
  KinResult r = robot_->direct(q, phi, phi_seed);
  if (!r) return r;
  r = robot_->direct_rates(q, phi, qd, J, a);
  if (!r) return r;
  const Vec phid = J * qd;
  const Vec phidd = J * qdd + a;
  Vec tau;
  joint_torques(phi, phid, phidd, payload_lb, tau);
  F.noalias() = J.transpose() * tau;   // virtual work: Fᵀδq = τᵀδφ (Eq. 48)
  for (int i = 0; i < na; ++i) F[i] += spec_.drives[i].rotor * qdd[i];
  return {};
}

// The default rates of the direct map: central differences (a model with a closed form
// overrides them).
KinResult Robot::direct_rates(const Vec& q, const Vec& phi, const Vec& qd, Matrix& J, Vec& jdot_qd) const {
  const int na = num_actuators(), nj = num_joints();
  J.resize(nj, na);
  Vec qp = q, qm = q, pp(nj), pm(nj);
  for (int k = 0; k < na; ++k) {
    const double h = 1e-6 * std::max(1.0, std::abs(q[k]));
    qp[k] = q[k] + h;
    qm[k] = q[k] - h;
    KinResult r = direct(qp, pp, &phi);
    if (r) r = direct(qm, pm, &phi);
    if (!r) return r;
    J.col(k) = (pp - pm) / (2 * h);
    qp[k] = qm[k] = q[k];
  }
  // J̇q̇ = d²φ/dt² along q̇ at q̈ = 0: a second central difference along q̇.
  const double n = qd.norm();
  jdot_qd = Vec::Zero(nj);
  if (n > 0) {
    const double h = 1e-4 / n;
    KinResult r = direct(q + h * qd, pp, &phi);
    if (r) r = direct(q - h * qd, pm, &phi);
    if (!r) return r;
    jdot_qd = (pp - 2 * phi + pm) / (h * h);
  }
  return {};
}

}  // namespace ups::kin
