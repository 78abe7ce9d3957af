// Checks of a point-to-point segment with proven step bounds: every set point of ticks 0..N
// against Limits, the same first violation (tick, kind, axis) as the dense walk that
// evaluates every tick, while evaluating only some ticks ("anchors"). Nothing between two
// anchors can cross a limit, by the bounds below; where a bound cannot be established the
// walk evaluates every tick (the dense check), so the answer never depends on a bound being
// tight, only on its being true.
//
// Where it applies: a point-to-point segment under the paper's law (§4.1, q(t) = q0 + (q1 −
// q0)·s(t), no time-optimal timing), on a robot whose kinematics give proven enclosures of
// the direct map (kin::Robot::direct_enclosure: the UPSarm, the D-H robots) and, when the
// description has a workspace or obstacles, bounds of the TCP's rates (tcp_rate_bounds).
// Everything else — Cartesian paths, combined Cartesian-joint paths, time-optimal moves,
// carriage moves, blends (Timeline::attach), a robot without the bounds — takes the dense
// walk (check_ticks_dense). A segment whose actuator proof below does not hold with its
// margins takes it too.
//
// 0. First, the whole segment from its two ends: tick 0 and tick N are checked by
//    Limits::check (N with tick N − 1's velocity and position, its direct map seeded from
//    tick 0's), and the ticks between are proven with no evaluation at all when the
//    actuator rules (1.) hold and, between the ends a and b,
//      - the joints: Robot::direct_enclosure_between(q_a, φ_a, q_b, φ_b) gives an enclosure
//        of direct(q) along the straight segment on the branch through both ends (the
//        UPSarm: joints 1–8 monotone, the wrist by a certified bound of its rate and its map
//        being one to one over its joint limits; upsarm.cpp) inside the joint limits (the
//        check's tolerance), and bounds tv_j of each joint's total variation along it;
//      - the TCP: every TCP between the ends lies on a path from p_a to p_b of length at most
//        ℓ = Σ_j (r_j + |D|)·tv_j + 1e-10 (r_j from tcp_rate_bounds over the enclosure), so in
//        the ellipsoid |x − p_a| + |x − p_b| ≤ ℓ, which holds every chord between two ticks
//        (it is convex). The workspace holds if the ellipsoid's extent along each axis, c_k ±
//        √(a²u_k² + b²(1 − u_k²)) (c the centre, a = ℓ/2, b² = a² − |p_b − p_a|²/4, u the
//        axis of the foci), is inside the box grown by the check's tolerance; an obstacle is
//        missed if d(p_a) + d(p_b) > ℓ (d the distance to the box, 1-Lipschitz: along the
//        path it stays above (d(p_a) + d(p_b) − ℓ)/2).
//    Where that falls short the interval is halved at a tick, whose direct map (seeded from
//    the interval's start: any root in the certified region is the branch's) and TCP are
//    evaluated, at most 8 times; an interval of one tick that is not proven, a direct map
//    that fails, or a violation at tick N hands the segment to the walk below, from tick 0.
// 1. The actuator-space rules, at every tick but the first and the last (ticks 0 and N are
//    always evaluated: the arm is at rest there, and which of the acceleration or the
//    deceleration limit a zero velocity is judged by is the check's own rule), are proven
//    analytically from the law's closed forms (timing.cpp). With V = ṡ_peak, Ta = Na·T_t,
//    Td = Nd·T_t (Na, Nd ≥ 1), the law's largest s̈ while speeding up is S_a = k_a·V/Ta and
//    while slowing down S_d = k_d·V/Td (k = 1 square, π/2 half-sine), and ṡ ∈ [0, V], s
//    non-decreasing. For actuator i moving D_i = |q1_i − q0_i|, at every instant
//      speed |q̇_i| ≤ D_i·V,   acceleration D_i·S_a (q̇·q̈ ≥ 0),   deceleration D_i·S_d (q̇·q̈ ≤ 0).
//    Travel: q(t) lies in the hull of q0 and q1 (Segment::eval clamps into it), which is
//    inside the travel when both ends are (checked exactly first). Velocity step: q̇ never changes sign, so between
//    ticks ||v1| − |v0|| = D_i·|ṡ1 − ṡ0| ≤ D_i·S·T_t with S that of the one phase the tick lies
//    in (phases start and end on whole ticks). Position step: inside a tick q̈ keeps its sign
//    (one phase), and p1 − p0 − T(v0 + v1)/2 = ∫₀ᵀ (T/2 − t)·q̈ dt, which for 0 ≤ ±q̈ ≤ a is at
//    most a·∫₀^{T/2}(T/2 − t) dt = a·T²/8: half the check's bound max(A, D)·T²/4. Each rule is
//    taken as proven only with a margin for the round-off of the sampled values: speeds and
//    accelerations 8ε relative, the velocity step 16ε·D_i·V/T_t, the position step 64ε·(|q0| +
//    |q1| + D_i + T_t·D_i·V) against the spare a·T²/8 (ε the double's epsilon).
// 2. The effective joints: over the ticks k..m between two anchors q stays on the straight
//    segment from q(k) to q(m) (q = q0 + (q1 − q0)·s with s non-decreasing; the hull clamp moves
//    a sample off it by round-off only, which the enclosures' widening covers), and direct(q)
//    in the enclosure [φ_lo, φ_hi] that the kinematics prove for that segment about the
//    anchor k (Robot::direct_enclosure_line: exact ranges of monotone joints, a
//    Newton–Kantorovich ball for the UPSarm's wrist; upsarm.cpp). Inside [min − tol, max +
//    tol] (the check's own tolerance), no tick of k..m breaks a joint limit.
// 3. The TCP: |∂p/∂φ_j| ≤ r_j for φ in the enclosure (tcp_rate_bounds: the reach of the chain
//    beyond a revolute joint with the prismatic joints' extents in the enclosure, plus a
//    run-time tool's offset; 1 for a prismatic one), and φ stays in the enclosure (by 2.),
//    so every TCP of k..m is
//    within ρ = Σ_j r_j·max(φ_hi_j − φ_a_j, φ_a_j − φ_lo_j) + 1e-10 of the anchor's (1e-10
//    in: far above the round-off of the chain's product at the reach of an arm). The
//    workspace then holds if the anchor's TCP is at least ρ inside the box grown by the
//    check's tolerance, and no chord between two ticks of k..m meets an obstacle if the
//    anchor's TCP is farther than ρ from it (the ball is convex and holds every chord).
// The walk (when 0. did not prove the segment): from anchor k it tries the ticks up to m = k + step (the whole segment first;
// then the last proven interval's length, a quarter longer when its first try held; a quarter
// shorter after a try that fails, halved below 5 ticks), and the next anchor is the last tick m of
// the interval it proved; when no tick beyond k can be proven it evaluates k + 1 (the dense
// step). Each anchor is checked by Limits::check with the previous tick's velocity and
// position (and its TCP when that was the anchor before), so every rule at every anchor is
// the check's own; every tick between two anchors is proven, so the first violation found is
// the first there is. An anchor's joints must lie in the enclosure its interval was proven
// with (the walk stayed on the branch); if not, the whole segment is checked densely.
#pragma once

#include <optional>
#include <vector>

#include "ups/planner.hpp"

namespace ups::plan {

/// What a walk did (for the tests and the benchmark): the anchors it evaluated, whether the
/// bounds applied at all, and the intervals [k, m] of ticks it proved.
struct SkipStats {
  int anchors = 0;
  int tries = 0;        // intervals tried (enclosures asked for)
  bool dense = false;   // the whole segment was walked tick by tick
  std::vector<std::pair<int, int>> proven;
  bool keep_intervals = false;   // record `proven` (the tests)
};

/// The first set point of `seg`'s ticks 0..N (the arm at rest before tick 0) that breaks
/// `limits`, with Violation::index its tick; nullopt when every one holds. The same answer as
/// check_ticks_dense, with fewer evaluations where the bounds above apply.
std::optional<Violation> check_ticks_fast(const Segment& seg, const Limits& limits, SkipStats* stats = nullptr);

/// Every tick, 0..N, through Limits::check: the reference walk.
std::optional<Violation> check_ticks_dense(const Segment& seg, const Limits& limits);

}  // namespace ups::plan
