// The numeric inverse is a pure function of (pose, seed, options): the same calls give the
// same results, bit for bit, whatever the machine's load and whatever was called before.
#include <gtest/gtest.h>

#include <cstring>
#include <thread>

#include "busy.hpp"
#include "common.hpp"
#include "dh_robot.hpp"

using namespace kt;

namespace {

// One call's outcome, compared bit for bit (the joint values by their bytes).
struct Outcome {
  KinStatus status = KinStatus::Ok;
  int iterations = 0;
  int axis = -1;
  Vec phi;
  bool operator==(const Outcome& o) const {
    return status == o.status && iterations == o.iterations && axis == o.axis && phi.size() == o.phi.size() &&
           std::memcmp(phi.data(), o.phi.data(), sizeof(double) * static_cast<std::size_t>(phi.size())) == 0;
  }
};

std::ostream& operator<<(std::ostream& os, const Outcome& o) {
  os << status_name(o.status) << " after " << o.iterations << " iterations, phi =";
  for (int i = 0; i < o.phi.size(); ++i) os << ' ' << o.phi[i];
  return os;
}

// A call of the inverse: a target and, for a warm call, a seed.
struct Call {
  Pose target;
  bool warm = false;
  Vec seed;
};

// A sequence of calls on `r`: cold and warm calls of random reachable poses, poses at the
// joint limits (the hard ones, which need restarts) and an unreachable pose.
std::vector<Call> calls_for(const Robot& r, int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::vector<Call> out;
  for (int k = 0; k < n; ++k) {
    Vec phi = random_joints(r, rng, k % 3 == 2 ? 0.0 : 0.01);
    if (k % 7 == 3)  // a joint on its limit
      phi[k % r.num_joints()] = (k / 7) % 2 ? r.info().joints[k % r.num_joints()].max : r.info().joints[k % r.num_joints()].min;
    Call c;
    c.target = r.forward(phi);
    if (k % 4 == 1) {
      c.warm = true;
      c.seed = phi;
      for (int i = 0; i < c.seed.size(); ++i) c.seed[i] += 0.03 * ((i % 2) ? 1 : -1);
    }
    out.push_back(c);
  }
  Call far;
  far.target = trans(0, 0, 0, 500, 0, 0);
  out.insert(out.begin() + n / 2, far);
  return out;
}

Outcome run_one(const Robot& r, const Call& c, Data* data = nullptr) {
  InverseOptions o;
  o.data = data;
  if (c.warm) o.seed = &c.seed;
  Outcome out;
  out.phi = Vec::Constant(r.num_joints(), -7.0);
  KinResult k = r.inverse(c.target, o, out.phi);
  out.status = k.status;
  out.iterations = k.iterations;
  out.axis = k.axis;
  return out;
}

std::vector<Outcome> run_all(const Robot& r, const std::vector<Call>& calls, Data* data = nullptr) {
  std::vector<Outcome> v;
  for (const Call& c : calls) v.push_back(run_one(r, c, data));
  return v;
}

void expect_same(const std::vector<Outcome>& ref, const std::vector<Outcome>& got, const char* what) {
  ASSERT_EQ(ref.size(), got.size()) << what;
  int differ = 0;
  for (std::size_t k = 0; k < ref.size(); ++k)
    if (!(ref[k] == got[k]) && differ++ < 3)
      ADD_FAILURE() << what << ": call " << k << " gave " << got[k] << "\n  instead of " << ref[k];
  EXPECT_EQ(differ, 0) << what << ": calls whose result differs, of " << ref.size();
}

const char* const kGeneric[] = {"puma560.toml", "upsarm-chain.toml"};

// Joint values (internal units) whose poses need more starts than the seed and the start
// table give (found by a scan of 100,000 poses with joints on their limits): the random
// restarts are exercised by these.
std::vector<Vec> hard_joints(const char* file) {
  if (std::string(file) == "puma560.toml")
    return {vec({2.7925268031909272, 0.78539816339744828, 3.6258019914545621, 0.49989200097922337, -1.7453292519943295,
                 -3.1225747126101795}),
            vec({0.33493933567025858, 0.78539816339744828, 3.9269908169872414, -1.9198621771937625, 1.6748050402735293,
                 -3.1909915559742812})};
  return {vec({27.007742711902509, -0.50886536561366036, 1.6383141357983917, 8.470774645678798, 10.847430245575122,
               31.077689812446941, 1.3608100258731148, 1.8325957145940461, 0.87266462599716477, 2.3533103613779511}),
          vec({-3.1664914607107515, -0.52359877559829882, 0.83894303367056344, 12.715623907953205, 0.30909721906076471,
               15.429732921360074, 1.8141675700158233, 1.821137193862024, 1.2905787991647544, 2.4434609527920612})};
}

}  // namespace

// (a) Two threads sharing one Robot, each with its own Data (and a third with none), get
// results bit-identical to a single-threaded run; their counters agree with it too.
namespace {
void expect_threads_agree(const Robot& robot, const std::vector<Call>& calls, const char* what) {
  Data alone(robot);
  const std::vector<Outcome> ref = run_all(robot, calls, &alone);
  EXPECT_GT(alone.counters.slsqp_fallbacks, 0) << what << ": the sequence should reach SLSQP";
  std::vector<Outcome> got[3];
  Data d0 = robot.make_data(), d1 = robot.make_data();
  Data* datas[3] = {&d0, &d1, nullptr};
  std::vector<std::thread> threads;
  for (int t = 0; t < 3; ++t)
    threads.emplace_back([&, t] {
      // Each thread walks the calls from another place, so the threads overlap in
      // different calls at every moment.
      const std::size_t n = calls.size(), from = t * n / 3;
      std::vector<Outcome> v(n);
      for (std::size_t k = 0; k < n; ++k) v[(from + k) % n] = run_one(robot, calls[(from + k) % n], datas[t]);
      got[t] = std::move(v);
    });
  for (auto& th : threads) th.join();
  for (int t = 0; t < 3; ++t) expect_same(ref, got[t], what);
  for (const Data* d : {&d0, &d1}) {
    EXPECT_EQ(d->counters.calls, alone.counters.calls) << what;
    EXPECT_EQ(d->counters.iterations, alone.counters.iterations) << what;
    EXPECT_EQ(d->counters.evaluations, alone.counters.evaluations) << what;
    EXPECT_EQ(d->counters.restarts, alone.counters.restarts) << what;
    EXPECT_EQ(d->counters.slsqp_fallbacks, alone.counters.slsqp_fallbacks) << what;
  }
}
}  // namespace

TEST(Determinism, ThreadsSharingARobotGetTheSingleThreadedResults) {
  for (const char* file : kGeneric) {
    auto robot = load_robot_file(robot_path(file));
    expect_threads_agree(*robot, calls_for(*robot, 200, 41), file);
    // SLSQP alone: NLopt in every call, on every thread at once.
    const auto& dh = dynamic_cast<const detail::DhRobot&>(*robot);
    detail::IkSettings s = dh.ik().settings();
    s.mode = detail::IkMode::Slsqp;
    auto slsqp = dh.with_settings(s);
    expect_threads_agree(*slsqp, calls_for(*slsqp, 60, 42), file);
  }
}

// The UPSarm shared by threads: cold direct kinematics (the look-up table) and the closed-form
// inverse give the single-threaded results.
TEST(Determinism, ThreadsSharingTheUpsArm) {
  auto robot = default_robot();
  std::mt19937_64 rng(43);
  std::vector<Vec> qs;
  std::vector<Pose> Ts;
  for (int k = 0; k < 300; ++k) {
    Vec phi = random_rule_joints(*robot, rng), q;
    ASSERT_TRUE(robot->indirect(phi, q));
    qs.push_back(q);
    Ts.push_back(robot->forward(phi));
  }
  auto run = [&](std::vector<Outcome>& out) {
    out.clear();
    for (std::size_t k = 0; k < qs.size(); ++k) {
      Outcome d, i;
      KinResult r = robot->direct(qs[k], d.phi);
      d.status = r.status, d.iterations = r.iterations;
      r = robot->inverse(Ts[k], InverseOptions{}, i.phi);
      i.status = r.status, i.iterations = r.iterations;
      out.push_back(d);
      out.push_back(i);
    }
  };
  std::vector<Outcome> ref, a, b;
  run(ref);
  std::thread ta([&] { run(a); }), tb([&] { run(b); });
  ta.join();
  tb.join();
  expect_same(ref, a, "upsarm");
  expect_same(ref, b, "upsarm");
}

// A Data made for one robot is refused by another: an error, not another robot's scratch.
TEST(Determinism, DataOfAnotherRobotIsRefused) {
  auto puma = load_robot_file(robot_path("puma560.toml"));
  auto other = load_robot_file(robot_path("puma560.toml"));
  Data data(*other);
  InverseOptions o;
  o.data = &data;
  Vec out = Vec::Constant(6, 3.0);
  KinResult r = puma->inverse(puma->forward(Vec::Zero(6)), o, out);
  EXPECT_EQ(r.status, KinStatus::InvalidInput);
  EXPECT_NE(std::string(r.detail).find("another robot"), std::string::npos);
  EXPECT_EQ(out[0], 3.0);
  EXPECT_EQ(data.counters.calls, 0);
  auto another_arm = default_robot();
  Data ups_data(*another_arm);
  o.data = &ups_data;
  EXPECT_EQ(arm().inverse(arm().forward(arm().home()), o, out).status, KinStatus::InvalidInput);
}

// (b) The same sequence of calls, run again with busy processes competing for the CPU, on
// the same robot object and on a freshly loaded one, gives the same results to the bit.
TEST(Determinism, SameCallsSameResultsOnALoadedMachine) {
  for (const char* file : kGeneric) {
    auto robot = load_robot_file(robot_path(file));
    const std::vector<Call> calls = calls_for(*robot, 240, 51);
    const std::vector<Outcome> quiet = run_all(*robot, calls);
    int solved = 0;
    for (const Outcome& o : quiet) solved += o.status == KinStatus::Ok;
    EXPECT_GE(solved, 236) << file;  // the unreachable pose fails; the others are reachable
    BusyProcesses busy(4);
    ASSERT_EQ(busy.started(), 4);
    expect_same(quiet, run_all(*robot, calls), file);
    auto fresh = load_robot_file(robot_path(file));
    Data data(*fresh);
    expect_same(quiet, run_all(*fresh, calls, &data), file);
    EXPECT_GT(data.counters.slsqp_fallbacks, 0) << file << ": the sequence should reach SLSQP";
  }
}

// (c) A cold call's result does not depend on what the robot was asked before: the first
// call on a freshly loaded robot and the same call after a history of other calls (cold,
// warm, failed) agree to the bit, with a Data or without. The targets are the poses of a
// scan that needed the most restarts — among them two known to need the random starts
// beyond the start table — and an unreachable one, which spends both solvers' budgets.
TEST(Determinism, ColdCallDoesNotDependOnEarlierCalls) {
  for (const char* file : kGeneric) {
    auto scan = load_robot_file(robot_path(file));
    std::vector<Call> pool = calls_for(*scan, 400, 61);
    for (const Vec& phi : hard_joints(file)) pool.push_back({scan->forward(phi), false, Vec()});
    std::vector<std::pair<long, std::size_t>> effort;
    for (std::size_t k = 0; k < pool.size(); ++k) {
      if (pool[k].warm) continue;
      Data d(*scan);
      run_one(*scan, pool[k], &d);
      effort.push_back({d.counters.restarts, k});
    }
    std::sort(effort.rbegin(), effort.rend());
    const std::vector<Call> history = calls_for(*scan, 60, 62);
    int random_starts = 0;
    for (int h = 0; h < 6; ++h) {
      const Call& c = pool[effort[h].second];
      auto first = load_robot_file(robot_path(file));
      Data fresh_data(*first);
      const Outcome a = run_one(*first, c, &fresh_data);
      // Beyond the seed and the 16 table starts of each solver that ran.
      random_starts += a.status == KinStatus::Ok && fresh_data.counters.restarts >= 17;
      auto used = load_robot_file(robot_path(file));
      Data data(*used);
      run_all(*used, history, &data);
      run_all(*used, history);
      EXPECT_EQ(a, run_one(*used, c, &data)) << file << ": pose " << effort[h].second;
      EXPECT_EQ(a, run_one(*used, c)) << file << ": pose " << effort[h].second << ", without a Data";
      // And again right after itself.
      EXPECT_EQ(a, run_one(*used, c, &data)) << file << ": pose " << effort[h].second << ", repeated";
    }
    EXPECT_GE(random_starts, 2) << file << ": the hard poses no longer reach the random starts (another start table?)";
  }
}
