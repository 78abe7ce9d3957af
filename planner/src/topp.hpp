// Time-optimal timing (`enable timeoptimal`): the fastest motion that keeps every actuator's
// programmed speed, acceleration and deceleration limits — and the tool-speed limits — at
// every instant, not merely at the ticks.
//
// ---- Cartesian paths: reachability analysis (Pham & Pham 2018, TOPP-RA) ----
//
// The actuator curve q(s), s ∈ [0, 1], is the C1 cubic Hermite of path.hpp. Along it
// q̇ = q'·ṡ and q̈ = q''·ṡ² + q'·s̈. With x = ṡ² and u = s̈ (so dx/ds = 2u), every limit of
// Limits is linear in (x, u):
//
//   speed          q'_i²·x ≤ V_i²
//   acceleration   −D_i ≤ σ_i·(q''_i·x + q'_i·u) ≤ A_i        σ_i = sign q'_i = sign q̇_i
//                  (speeding up when σ·q̈ ≥ 0, slowing down otherwise: Limits' rule). The grid
//                  has a point wherever some q'_i vanishes, so σ_i is constant inside every
//                  interval; at a point where q'_i = 0 (the actuator momentarily at rest),
//                  |q''_i·x| ≤ min(A_i, D_i), whichever way Limits reads a zero speed.
//   tool speed     |p'|²·x ≤ v_lin²,  |θ'|²·x ≤ ω_ang²        (linearspeed, angularspeed)
//
// The grid s_0 < … < s_M contains every node of the path (q'' jumps there) and points inside
// each node interval (r to begin with, more where the profile needs them: topp_refine),
// Δ_j = s_{j+1} − s_j. On interval j, u_j is constant, so
// x_{j+1} = x_j + 2Δ·u_j and s(t) is a quadratic in t; the constraints are imposed at both
// ends of every interval with the interval's own polynomial (TOPP-RA's "interpolation"
// discretisation). That leaves a linear program in two variables per interval:
//
//   backward   K_M = 0 (rest at the end);  K_j = max { x : ∃u, (x, u) within interval j's
//              constraints, 0 ≤ x + 2Δu ≤ K_{j+1} }   — the controllable set [0, K_j]
//   forward    x_0 = 0;  u_j = the largest u within interval j's constraints at x_j with
//              x_j + 2Δu ≤ K_{j+1};  x_{j+1} = x_j + 2Δ·u_j
//
// which is optimal for the discretised problem (Pham & Pham 2018, Theorem 1: the greedy
// forward pass over controllable sets maximises ṡ at every grid point). The two-variable
// programs are solved by eliminating u (Fourier–Motzkin): with upper bounds u ≤ P_k + R_k·x
// and lower bounds u ≥ p_k + r_k·x, the feasible x form the interval where the concave
// g(x) = min_k (P_k + R_k x) − max_k (p_k + r_k x) is ≥ 0; g(0) ≥ 0 (x = u = 0 is always
// feasible, so 0 is in every K_j), and the largest root is found from the right by
// intersecting the two active lines until g ≥ 0 (each step lands on a breakpoint, finitely
// many).
//
// Between the grid points. Within an interval, q' is quadratic and q'' linear in s, and x is
// linear in s, so
//   the speed:  q'_i(s)²·x(s) ≤ max_interval(q'_i²)·max(x_j, x_{j+1}): imposing
//               x ≤ V_i²/max_interval(q'_i²) at both ends bounds it everywhere (exactly);
//   the acceleration f(s) = σ(q''(s)·x(s) + q'(s)·u) is a quadratic in s with
//               f'' = σ(2q'''·x' + q'''·u) = 5σ·q'''·u (q'''' = 0, x' = 2u), so on the interval
//               f ≤ max(f(s_j), f(s_{j+1})) + 5|u|·|q'''|·Δ²/8 (and likewise from below).
// The ends are therefore imposed with the margin μ = 5|u_j|·|q'''_i|·Δ²/8: solve, compute each
// interval's μ from its u_j, and where an end value does not leave it, impose 1.5 μ there and
// solve again (a few rounds). The result keeps every limit at every instant of the continuous
// curve — so the velocity-step and position-step rules of Limits, which a motion within the
// limits at every instant always passes (planner.hpp), hold between any two ticks, and no
// rounding to ticks can break them. The tool speed is imposed with the larger of its two node
// values over each node interval (|p'| is constant on lines and arcs).
//
// Whole ticks. The optimum lasts T* seconds; the segment lasts N = ⌈T*/T_t⌉ ticks, and the
// profile is stretched by f = N·T_t/T* ≥ 1 (ṡ by 1/f, s̈ by 1/f²): every speed falls by 1/f,
// every acceleration by 1/f², and the sign of each q̇·q̈ is unchanged, so every limit that held
// still holds. The checked set points are then the samples of this stretched curve, and plan()
// checks each one with Limits (what is checked is what is sent).
#pragma once

#include <vector>

#include "path.hpp"

namespace ups::plan {

/// The discretised problem above, for one path and one set of limits.
struct ToppProblem {
  int n = 0;                 // actuators
  int M = 0;                 // intervals
  std::vector<double> s;     // the grid, M + 1 points from 0 to 1
  std::vector<double> delta; // Δ_j = s_{j+1} − s_j
  /// Where interval j lies: node interval `cell`, local parameters w0 < w1 in [0, 1].
  struct Piece {
    int cell = 0;
    double w0 = 0, w1 = 1;
  };
  std::vector<Piece> pieces;
  /// Per interval j and actuator i (rows[j·n + i]): σ·q' and σ·q'' at both ends of the
  /// interval (the interval's own polynomial), |q'''| on it, the bounds of σ·q̈ inside it
  /// (lo, hi) and at each end (an end where q' = 0, the arm's speed zero there, has the
  /// smaller of A and D both ways: Limits counts a zero speed as speeding up).
  struct Row {
    double a0 = 0, b0 = 0, a1 = 0, b1 = 0, jerk = 0, lo = 0, hi = 0, lo0 = 0, hi0 = 0, lo1 = 0, hi1 = 0;
  };
  std::vector<Row> rows;
  std::vector<double> xcap;  // per interval: x ≤ xcap at both ends (speed and tool speed)
  std::vector<double> mu;    // per row: the interior margin imposed on its ends
  /// Is (x, u) on interval j within its constraints (end speeds included), to a relative tol?
  bool feasible(int j, double x, double u, double tol = 1e-9) const;
};

/// The solution: x_j = ṡ² at the grid points, u_j = s̈ on each interval, the times t_j.
struct ToppSolution {
  std::vector<double> x, u, t;
  double duration = 0;
  bool ok = false;
};

/// The problem for `path` under `limits` (V, A, D as given: pass Limits::scaled for the
/// programmed fractions), with the tool-speed limits (0 = none) and `refine` grid intervals
/// per node interval. `margin` < 1 scales every limit (a relative safety margin).
ToppProblem topp_problem(const PathTable& path, const Limits& limits, double linear_speed, double angular_speed,
                         int refine, double margin = 1 - 1e-9);
/// The same on the given pieces (each within one node interval, in order, covering [0, 1]).
ToppProblem topp_problem(const PathTable& path, const Limits& limits, double linear_speed, double angular_speed,
                         std::vector<ToppProblem::Piece> pieces, double margin = 1 - 1e-9);
/// Where a solution's piecewise-constant s̈ leaves much of a limit unused inside an interval
/// (an acceleration bound that holds at one end of the interval and falls off by more than
/// `variation` of the limit at the other), split the interval so the fall-off is about
/// `variation` (at most 64 pieces each): the grid is fine where the path bends fast.
std::vector<ToppProblem::Piece> topp_refine(const ToppProblem& p, const ToppSolution& sol, double variation);
/// The time-optimal profile of a path: solve on `refine` pieces per node interval, refine
/// where the profile leaves more than 1 % of a limit unused (topp_refine), solve with the
/// interior margins (topp_solve_proven).
ToppSolution topp_path(const PathTable& path, const Limits& limits, double linear_speed, double angular_speed,
                       int refine, double margin, ToppProblem& problem);
/// Reachability analysis and the greedy forward pass on the problem as it stands.
ToppSolution topp_solve(const ToppProblem& p);
/// Solve with the interior margins μ (the rounds described above).
ToppSolution topp_solve_proven(ToppProblem& p);

/// One actuator's law in a synchronized point-to-point move: the paper's shapes with phase
/// times of its own (seconds; its phase boundaries need not fall on ticks), s from 0 to 1 over
/// `total` seconds (sync.cpp).
struct AxisLaw {
  double accel = 0, slew = 0, decel = 0, total = 0;   // seconds
  double rate = 0;                                    // ṡ during the cruise, 1/s (0: holds still)
  Profile accel_profile = Profile::Square, decel_profile = Profile::Square;
  void eval(double t, double& s, double& sd, double& sdd, bool left = false) const;
};

/// The timing of a time-optimal segment.
struct OptimalTiming {
  /// Cartesian: grid times (stretched onto whole ticks), s and ṡ at the grid points, s̈ on
  /// each interval (a quadratic s(t) per interval). Empty for point-to-point.
  std::vector<double> t, s, sd, sdd;
  double stretch = 1;   // f = N·T_t/T*: the slack of rounding the optimum T* up to whole ticks
  /// Per interval: no constraint of its own is reached on it — the discrete profile switches
  /// there between arcs of the optimum (an acceleration bound, a deceleration bound, the
  /// speed limit), which the continuous optimum does in an instant.
  std::vector<char> switching;
  /// Point-to-point: one law per actuator, every one lasting the segment's ticks.
  std::vector<AxisLaw> axes;
  /// s, ṡ, s̈ of the Cartesian profile at t seconds (0 at and before 0; 1 from the end on,
  /// unless `left`: the limit from the left, as TimeLaw::eval).
  void eval(double t, double& s, double& sd, double& sdd, bool left = false) const;
};

/// The stretched profile of `sol` on the problem's grid lasting `ticks` whole ticks.
std::shared_ptr<const OptimalTiming> topp_timing(const ToppSolution& sol, const ToppProblem& p, int ticks, double tick);

/// Synchronized time-optimal point-to-point (Ruckig's two steps, for rest-to-rest moves of
/// the paper's profiles): see sync.cpp. Fills one law per actuator lasting the least number
/// of whole ticks in which every actuator can make its move; returns that number.
int sync_laws(const Vec& distance, const Limits& programmed, Profile accel, Profile decel, std::vector<AxisLaw>& laws);
/// The least time one actuator needs (the paper's law at full speed), and its law fitted to T ≥ that.
double axis_min_time(double distance, double v, double a, double d, Profile accel, Profile decel);
AxisLaw axis_fit(double distance, double v, double a, double d, Profile accel, Profile decel, double T);

}  // namespace ups::plan
