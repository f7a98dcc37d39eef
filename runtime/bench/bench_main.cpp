// handoff-bench: the latency, allocation and jitter figures for one
// policy. Prints a human summary and (--json FILE) the same figures as JSON, which
// scripts/bench merges with the Python loop's figures into one table.
//
//   handoff-bench --policy PATH [--iterations N] [--jitter-seconds S] [--json FILE]
//                 [--robot YAML] [--controller YAML] [--cpu C] [--rt-priority P]
//   handoff-bench --version
//
// The policy tick is broken down by stage from the controller's own stage clocks
// (TickTelemetry). Allocations are counted on every timed tick, and attributed in a
// separate pass (the stack walk is slow): ONNX Runtime's own versus ours, with the
// stacks of any of ours printed. HANDOFF_BENCH_ATTRIBUTE_TIMED=1 attributes the timed
// ticks too (their stacks on stderr; their times then mean nothing).
//
// Figures are printed, never asserted: a busy machine should give worse numbers,
// not a failing build.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "action/action_processor.hpp"
#include "allocation_counter.hpp"
#include "common/command_line.hpp"
#include "common/log.hpp"
#include "contract/policy_contract.hpp"
#include "common/robot_config.hpp"
#include "common/version.hpp"
#include "controller/controller.hpp"
#include "loop/rate_loop.hpp"
#include "observation/observation_builder.hpp"
#include "policy/policy_runner.hpp"
#include "runtime_file/runtime_file.hpp"

namespace {
using handoff::CommandVector;
using handoff::Controller;
using handoff::ControllerConfig;
using handoff::PolicyContract;
using handoff::RobotConfig;
using handoff::RobotState;
using handoff::SafetyMode;
using Clock = std::chrono::steady_clock;

double us_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

struct Stats {
  size_t count = 0;
  double min = 0, mean = 0, p50 = 0, p99 = 0, p999 = 0, max = 0;
};

// Nearest-rank percentiles (sorts a copy; called outside any timed region).
Stats summarize(std::vector<double> v) {
  Stats s;
  s.count = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto rank = [&](double q) {
    const size_t i = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size())));
    return v[std::min(v.size() - 1, i == 0 ? 0 : i - 1)];
  };
  double sum = 0;
  for (double x : v) sum += x;
  s.min = v.front();
  s.max = v.back();
  s.mean = sum / static_cast<double>(v.size());
  s.p50 = rank(0.50);
  s.p99 = rank(0.99);
  s.p999 = rank(0.999);
  return s;
}

std::string stats_json(const Stats& s) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "{\"count\": %zu, \"min\": %.3f, \"mean\": %.3f, \"p50\": %.3f, \"p99\": %.3f, \"p999\": %.3f, "
                "\"max\": %.3f}",
                s.count, s.min, s.mean, s.p50, s.p99, s.p999, s.max);
  return buf;
}

void print_stats(const char* label, const Stats& s, const char* unit = "us") {
  std::printf("  %-38s p50 %9.2f  p99 %9.2f  p99.9 %9.2f  max %9.2f %s  (n=%zu)\n", label, s.p50, s.p99, s.p999,
              s.max, unit, s.count);
}

// Deterministic noise (xorshift) so every run and the Python loop see comparable states.
struct Noise {
  uint64_t x = 0x9E3779B97F4A7C15ull;
  double next() {  // uniform in [-1, 1)
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    return static_cast<double>(x >> 11) * (2.0 / 9007199254740992.0) - 1.0;
  }
};

// A bank of realistic states: default pose + small joint noise, a slightly tilted
// IMU and small rates. Built once; the timed loop only copies into a sized state.
std::vector<RobotState> make_states(const RobotConfig& robot, int count) {
  Noise noise;
  std::vector<RobotState> states(count);
  const std::vector<double> pose = robot.default_pose();
  for (RobotState& s : states) {
    s.resize(robot.num_joints());
    for (int j = 0; j < robot.num_joints(); ++j) {
      s.q[j] = pose[j] + 0.02 * noise.next();
      s.dq[j] = 0.2 * noise.next();
      s.tau[j] = 1.0 * noise.next();
    }
    const double roll = 0.03 * noise.next(), pitch = 0.03 * noise.next();
    s.imu.quat_wxyz = {std::cos(roll / 2) * std::cos(pitch / 2), std::sin(roll / 2) * std::cos(pitch / 2),
                       std::cos(roll / 2) * std::sin(pitch / 2), -std::sin(roll / 2) * std::sin(pitch / 2)};
    s.imu.gyro = {0.1 * noise.next(), 0.1 * noise.next(), 0.1 * noise.next()};
    s.imu.accel = {0.2 * noise.next(), 0.2 * noise.next(), 9.81 + 0.2 * noise.next()};
  }
  return states;
}

void copy_state(const RobotState& from, RobotState* to, int64_t time_ns) {
  std::copy(from.q.begin(), from.q.end(), to->q.begin());
  std::copy(from.dq.begin(), from.dq.end(), to->dq.begin());
  std::copy(from.tau.begin(), from.tau.end(), to->tau.begin());
  to->imu = from.imu;
  to->time_ns = time_ns;
  ++to->tick;
}

// Steal time of `cpu` (or all CPUs when < 0) in ms, from /proc/stat: time the
// hypervisor ran something else on our vCPU, which no scheduler setting inside the
// guest can prevent. -1 when unavailable.
double steal_ms(int cpu) {
  std::ifstream in("/proc/stat");
  const std::string want = cpu < 0 ? "cpu" : "cpu" + std::to_string(cpu);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::string name;
    fields >> name;
    if (name != want) continue;
    long long v[8] = {};
    for (long long& x : v) fields >> x;
    const long hz = sysconf(_SC_CLK_TCK);
    return fields ? static_cast<double>(v[7]) * 1000.0 / static_cast<double>(hz > 0 ? hz : 100) : -1.0;
  }
  return -1.0;
}

struct Options {
  std::string policy;
  std::string robot = "config/robots/g1_29dof.yaml";
  std::string controller = "config/runtime/sim.yaml";
  std::string json;
  int iterations = 5000;        // policy ticks (and raw runs) measured
  double jitter_seconds = 10.0;
  int cpu = -2;                 // -2: the last CPU; -1: no pinning
  int rt_priority = 80;         // SCHED_FIFO for the jitter loop when permitted; 0 = off
};

void print_usage(FILE* out) {
  std::fprintf(out,
               "usage: handoff-bench --policy PATH [--iterations N] [--jitter-seconds S] "
               "[--json FILE] [--robot YAML] [--controller YAML] [--cpu C|-1] [--rt-priority P]\n"
               "       handoff-bench --version\n");
}

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr, "handoff-bench: %s\n", why);
  print_usage(stderr);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  handoff::CommandLine line;
  line.text("--policy", &o.policy)
      .text("--robot", &o.robot)
      .text("--controller", &o.controller)
      .text("--json", &o.json)
      .integer("--iterations", &o.iterations, 100)
      .number("--jitter-seconds", &o.jitter_seconds, 0.0)
      .integer("--cpu", &o.cpu, -2)
      .integer("--rt-priority", &o.rt_priority, 0, 99)
      .required("--policy");
  switch (line.parse(argc, argv)) {
    case handoff::CommandLine::Result::kHelp:
      print_usage(stdout);
      std::exit(0);
    case handoff::CommandLine::Result::kVersion:
      handoff::print_version(stdout, "handoff-bench");
      std::exit(0);
    case handoff::CommandLine::Result::kError:
      usage(line.error().c_str());
    case handoff::CommandLine::Result::kOk:
      break;
  }
  return o;
}

struct Results {
  Stats policy_tick, tracker_tick, raw_inference, overhead_per_tick, overhead_direct, jitter_abs, period, wake_latency;
  // Composite contracts: per-stage time on policy ticks while walking (observation,
  // inference, IK + arm feed-forward) and, in a second phase at z 0.60, IK + stance.
  Stats stage_obs, stage_inference, stage_wbc_walking, stage_wbc_stance;
  // Every contract, policy ticks: action processing, CoP filter (when enabled), tracker
  // (targets in, command out), fault monitor; and the last two on tracker-only ticks.
  Stats stage_action, stage_cop, stage_tracker, stage_monitor, stage_tracker_only, stage_monitor_only;
  bool cop_enabled = false;
  // The attribution pass: allocations per tick by whom (ours must be 0 everywhere).
  long attributed_policy_ticks = 0, attributed_tracker_ticks = 0;
  long attributed_policy_ours = 0, attributed_policy_ort = 0, attributed_tracker_ours = 0;
  bool attribution = false;
  long stance_allocs_total = 0, stance_ticks = 0;
  double tracker_ticks_allocs_per_tick = 0, policy_tick_allocs_mean = 0, ort_run_allocs_mean = 0;
  long tracker_ticks_allocs_total = 0, policy_tick_allocs_max = 0, ort_run_allocs_max = 0, direct_allocs_total = 0;
  long tracker_ticks = 0, policy_ticks = 0;
  int64_t overruns = 0;
  double steal_ms = -1;  // on the loop's CPU during the 50 Hz loop
  bool fifo = false, pinned = false;
  int cpu = -1;
};

}  // namespace

int main(int argc, char** argv) {
  handoff::logging::set_tag("bench");
  const Options opt = parse(argc, argv);
  Results r;
  try {
    const RobotConfig robot = RobotConfig::load(opt.robot);
    const PolicyContract contract = PolicyContract::load(opt.policy);
    ControllerConfig config = handoff::RuntimeFile::load(opt.controller).controller;

    // Pin first so everything below (ORT runs on the calling thread: 1 intra, 1 inter)
    // shares one core. The last CPU is usually the least busy with interrupts.
    const unsigned ncpu = std::max(1u, std::thread::hardware_concurrency());
    r.cpu = opt.cpu == -2 ? static_cast<int>(ncpu) - 1 : opt.cpu;
    r.pinned = handoff::apply_realtime({0, r.cpu}).pinned;

    const int n = robot.num_joints();
    const std::vector<RobotState> bank = make_states(robot, 97);  // prime: decorrelates from decimation
    RobotState state;
    state.resize(n);

    // ---- 1. Controller::update at the tracker rate, in POLICY.
    Controller controller;
    controller.configure(robot, contract, config);
    const int64_t period_ns = static_cast<int64_t>(std::llround(1e9 / config.tracker_rate_hz));
    int64_t time_ns = 1'000'000'000;
    controller.activate(time_ns);
    copy_state(bank[0], &state, time_ns);
    controller.request(handoff::OperatorRequest::kStart, time_ns);
    CommandVector command = contract.command.hold;
    command[handoff::kVx] = 0.4;  // walking: the gait clock advances
    command[handoff::kWz] = 0.1;
    int64_t k = 0;
    auto tick = [&]() -> double {
      time_ns += period_ns;
      copy_state(bank[k++ % bank.size()], &state, time_ns);
      if (k % 50 == 0) controller.set_command(command, time_ns);  // a 10 Hz planner, outside the timed span
      const Clock::time_point t0 = Clock::now();
      controller.update(time_ns, period_ns, state);
      return us_between(t0, Clock::now());
    };
    controller.set_command(command, time_ns);
    const int64_t stand_ticks = static_cast<int64_t>(std::ceil(config.stand_up_duration_s * config.tracker_rate_hz)) + 10;
    for (int64_t i = 0; i < stand_ticks && controller.mode() != SafetyMode::kPolicy; ++i) tick();
    if (controller.mode() != SafetyMode::kPolicy) {
      std::fprintf(stderr, "handoff-bench: controller did not reach POLICY (mode %s)\n", handoff::to_string(controller.mode()));
      return 1;
    }
    const int decimation = contract.decimation(config.tracker_rate_hz);
    for (int i = 0; i < 200 * decimation; ++i) tick();  // warm caches, ORT arena, branch predictors

    std::vector<double> policy_us, tracker_us, overhead_us, obs_us, inference_us, wbc_us;
    std::vector<double> action_us, cop_us, tracker_stage_us, monitor_us, tracker_only_us, monitor_only_us;
    for (std::vector<double>* v : {&policy_us, &obs_us, &inference_us, &wbc_us, &overhead_us, &action_us, &cop_us,
                                   &tracker_stage_us, &monitor_us}) {
      v->reserve(opt.iterations);
    }
    for (std::vector<double>* v : {&tracker_us, &tracker_only_us, &monitor_only_us}) {
      v->reserve(static_cast<size_t>(opt.iterations) * decimation);
    }
    r.cop_enabled = config.cop_filter.enabled;
    if (std::getenv("HANDOFF_BENCH_ATTRIBUTE_TIMED")) handoff::bench::set_attribution(true);
    // Observations the controller fed the policy, replayed for the raw-inference figure.
    std::vector<std::vector<float>> seen_obs;
    const size_t keep_obs = 64;
    seen_obs.reserve(keep_obs);
    while (static_cast<int>(policy_us.size()) < opt.iterations) {
      double us = 0.0;
      long allocs = 0;
      {  // the tick alone: the bookkeeping below allocates (seen_obs) and is not the controller's
        const handoff::bench::AllocationCount scope;
        us = tick();
        allocs = scope.count();
      }
      const handoff::TickTelemetry& t = controller.telemetry();
      if (controller.mode() != SafetyMode::kPolicy) {
        std::fprintf(stderr, "handoff-bench: controller left POLICY during the run\n");
        return 1;
      }
      if (t.policy_ran) {
        policy_us.push_back(us);
        overhead_us.push_back(us - t.policy_us);  // everything in update() but Session::Run
        obs_us.push_back(t.obs_us);
        inference_us.push_back(t.policy_us);
        wbc_us.push_back(t.wbc_us);
        action_us.push_back(t.action_us);
        if (r.cop_enabled) cop_us.push_back(t.cop_us);
        tracker_stage_us.push_back(t.tracker_us);
        monitor_us.push_back(t.monitor_us);
        r.policy_tick_allocs_max = std::max(r.policy_tick_allocs_max, allocs);
        r.policy_tick_allocs_mean += static_cast<double>(allocs);
        ++r.policy_ticks;
        if (seen_obs.size() < keep_obs) seen_obs.push_back(t.observation);
      } else {
        tracker_us.push_back(us);
        tracker_only_us.push_back(t.tracker_us);
        monitor_only_us.push_back(t.monitor_us);
        r.tracker_ticks_allocs_total += allocs;
        ++r.tracker_ticks;
      }
    }
    r.policy_tick_allocs_mean /= static_cast<double>(std::max<long>(1, r.policy_ticks));
    r.tracker_ticks_allocs_per_tick =
        static_cast<double>(r.tracker_ticks_allocs_total) / static_cast<double>(std::max<long>(1, r.tracker_ticks));
    r.policy_tick = summarize(policy_us);
    r.tracker_tick = summarize(tracker_us);
    r.overhead_per_tick = summarize(overhead_us);
    r.stage_obs = summarize(obs_us);
    r.stage_inference = summarize(inference_us);
    r.stage_action = summarize(action_us);
    r.stage_cop = summarize(cop_us);
    r.stage_tracker = summarize(tracker_stage_us);
    r.stage_monitor = summarize(monitor_us);
    r.stage_tracker_only = summarize(tracker_only_us);
    r.stage_monitor_only = summarize(monitor_only_us);

    // ---- 1b. who allocates: the same ticks again, each allocation attributed by its stack.
    if (std::getenv("HANDOFF_BENCH_ATTRIBUTE_TIMED")) handoff::bench::print_our_allocation_stacks(stderr);
    r.attribution = handoff::bench::set_attribution(true);
    handoff::bench::clear_our_allocation_stacks();
    while (r.attributed_policy_ticks < opt.iterations) {
      const handoff::bench::AllocationCount scope;
      tick();
      if (controller.telemetry().policy_ran) {
        ++r.attributed_policy_ticks;
        r.attributed_policy_ours += scope.ours();
        r.attributed_policy_ort += scope.ort();
      } else {
        ++r.attributed_tracker_ticks;
        r.attributed_tracker_ours += scope.ours();
      }
    }
    handoff::bench::set_attribution(false);
    if (contract.is_composite()) {
      r.stage_wbc_walking = summarize(wbc_us);
      // Stance: stand still at z 0.60 (the stance solves every policy tick from blend start).
      CommandVector low = contract.command.hold;
      low[handoff::kHeight] = 0.60;
      command = low;
      controller.set_command(command, time_ns);
      for (int i = 0; i < 60 * decimation; ++i) tick();  // into the stance, past the blend
      std::vector<double> stance_us;
      stance_us.reserve(opt.iterations);
      while (static_cast<int>(stance_us.size()) < opt.iterations) {
        const handoff::bench::AllocationCount scope;
        tick();
        const handoff::TickTelemetry& t = controller.telemetry();
        if (t.policy_ran) {
          stance_us.push_back(t.wbc_us);
        } else {
          r.stance_allocs_total += scope.count();
          ++r.stance_ticks;
        }
      }
      r.stage_wbc_stance = summarize(stance_us);
      std::printf("  composite mode after the stance phase: %s\n", handoff::to_string(controller.telemetry().wbc.mode));
    }

    // ---- 2. raw ONNX Runtime: PolicyRunner::run alone on the same observations.
    handoff::PolicyRunner bare;
    bare.load(contract);
    const size_t in_dim = static_cast<size_t>(bare.input_dim());
    for (int i = 0; i < 200; ++i) {
      std::copy(seen_obs[i % seen_obs.size()].begin(), seen_obs[i % seen_obs.size()].end(), bare.input());
      bare.run();
    }
    std::vector<double> raw_us;
    raw_us.reserve(opt.iterations);
    for (int i = 0; i < opt.iterations; ++i) {
      const std::vector<float>& obs = seen_obs[i % seen_obs.size()];
      std::copy(obs.begin(), obs.begin() + static_cast<std::ptrdiff_t>(in_dim), bare.input());
      const handoff::bench::AllocationCount scope;
      const Clock::time_point t0 = Clock::now();
      bare.run();
      const Clock::time_point t1 = Clock::now();
      const long allocs = scope.count();
      raw_us.push_back(us_between(t0, t1));
      r.ort_run_allocs_max = std::max(r.ort_run_allocs_max, allocs);
      r.ort_run_allocs_mean += static_cast<double>(allocs);
    }
    r.ort_run_allocs_mean /= opt.iterations;
    r.raw_inference = summarize(raw_us);

    // ---- 3. direct: ObservationBuilder::build + input copy + ActionProcessor::process,
    // the policy-step work of ours, on a fixed action output.
    {
      handoff::ObservationBuilder obs_builder;
      obs_builder.configure(robot, contract);
      handoff::ActionProcessor action;
      action.configure(robot, contract);
      std::vector<double> last_action(contract.num_actions(), 0.0), targets = robot.default_pose();
      std::vector<float> input(obs_builder.total_dim(), 0.0f);
      std::vector<float> raw_action(bare.output(), bare.output() + bare.output_dim());
      std::vector<double> direct_us;
      direct_us.reserve(opt.iterations);
      for (int i = 0; i < opt.iterations + 200; ++i) {
        copy_state(bank[i % bank.size()], &state, time_ns);
        const handoff::bench::AllocationCount scope;
        const Clock::time_point t0 = Clock::now();
        const std::vector<float>& obs = obs_builder.build(state, command, last_action.data());
        std::copy(obs.begin(), obs.end(), input.begin());
        action.process(raw_action.data(), last_action.data(), targets.data());
        const Clock::time_point t1 = Clock::now();
        if (i >= 200) {
          direct_us.push_back(us_between(t0, t1));
          r.direct_allocs_total += scope.count();
        }
      }
      r.overhead_direct = summarize(direct_us);
    }

    // ---- 6. free-running 50 Hz loop (the policy rate): RateLoop + Controller::update,
    // one policy step per wake. Real time, real sleeps.
    {
      ControllerConfig loop_config = config;
      loop_config.tracker_rate_hz = 1.0 / contract.control_period_s;
      loop_config.stand_up_duration_s = 0.1;
      Controller loop_controller;
      loop_controller.configure(robot, contract, loop_config);
      r.fifo = opt.rt_priority > 0 && handoff::apply_realtime({opt.rt_priority, -1}).fifo_applied;
      handoff::RateLoop loop(loop_config.tracker_rate_hz);
      const int64_t nominal = loop.period_ns();
      const int64_t wakes = std::max<int64_t>(10, static_cast<int64_t>(opt.jitter_seconds * loop_config.tracker_rate_hz));
      std::vector<double> jitter, periods, latency;
      jitter.reserve(wakes);
      periods.reserve(wakes);
      latency.reserve(wakes);
      const double steal_before = steal_ms(r.cpu);
      loop.start();
      loop_controller.activate(handoff::monotonic_ns());
      bool started = false;
      for (int64_t i = 0; i < wakes; ++i) {
        const handoff::RateLoop::Tick t = loop.wait();
        copy_state(bank[i % bank.size()], &state, t.time_ns);
        if (!started) {
          loop_controller.set_command(command, t.time_ns);
          loop_controller.request(handoff::OperatorRequest::kStart, t.time_ns);
          started = true;
        }
        if (i % 5 == 0) loop_controller.set_command(command, t.time_ns);
        loop_controller.update(t.time_ns, t.period_ns, state);
        if (i >= 10) {  // skip the start (stand-up, first sleeps)
          periods.push_back(static_cast<double>(t.period_ns) * 1e-3);
          jitter.push_back(std::abs(static_cast<double>(t.period_ns - nominal)) * 1e-3);
        }
      }
      if (r.fifo) {  // back to the default scheduler: the rest is bookkeeping
        sched_param p{};
        pthread_setschedparam(pthread_self(), SCHED_OTHER, &p);
      }
      const double steal_after = steal_ms(r.cpu);
      if (steal_before >= 0 && steal_after >= 0) r.steal_ms = steal_after - steal_before;
      r.overruns = loop.overruns();
      r.jitter_abs = summarize(jitter);
      r.period = summarize(periods);
      const handoff::SampleStats::Summary lat = loop.latency_us().summary();
      r.wake_latency.count = lat.count;
      r.wake_latency.p50 = lat.p50;
      r.wake_latency.p99 = lat.p99;
      r.wake_latency.p999 = lat.p999;
      r.wake_latency.max = lat.max;
      r.wake_latency.mean = lat.mean;
      r.wake_latency.min = lat.min;
      if (loop_controller.mode() != SafetyMode::kPolicy) {
        std::fprintf(stderr, "handoff-bench: jitter loop controller not in POLICY at the end (%s)\n",
                     handoff::to_string(loop_controller.mode()));
      }
    }

    // ---- report
    const double ratio = r.raw_inference.p50 > 0 ? r.policy_tick.p50 / r.raw_inference.p50 : 0.0;
    std::printf("handoff-bench: %s (%s), input %d, cpu %d%s, SCHED_FIFO %s\n", contract.name.c_str(),
                opt.policy.c_str(), bare.input_dim(), r.cpu, r.pinned ? " pinned" : " (not pinned)",
                r.fifo ? "granted" : "not granted");
    print_stats("policy tick (Controller::update)", r.policy_tick);
    print_stats("tracker-only tick", r.tracker_tick);
    print_stats("raw inference (PolicyRunner::run)", r.raw_inference);
    std::printf("  policy tick / raw inference (p50)      %.3f\n", ratio);
    print_stats("overhead per tick (tick - Run)", r.overhead_per_tick);
    print_stats("overhead direct (obs+copy+action)", r.overhead_direct);
    std::printf("  allocations: tracker ticks %ld in %ld ticks; policy tick mean %.2f max %ld; "
                "ORT Run (bare) mean %.1f max %ld; obs+action %ld in %d steps\n",
                r.tracker_ticks_allocs_total, r.tracker_ticks, r.policy_tick_allocs_mean, r.policy_tick_allocs_max,
                r.ort_run_allocs_mean, r.ort_run_allocs_max, r.direct_allocs_total, opt.iterations);
    const double policy_ticks_a = static_cast<double>(std::max<long>(1, r.attributed_policy_ticks));
    if (r.attribution) {
      std::printf("  allocations by whom (%ld policy + %ld tracker-only ticks): per policy tick ORT %.2f, ours %.4f "
                  "(%ld); tracker-only ticks ours %ld  target ours 0: %s\n",
                  r.attributed_policy_ticks, r.attributed_tracker_ticks,
                  static_cast<double>(r.attributed_policy_ort) / policy_ticks_a,
                  static_cast<double>(r.attributed_policy_ours) / policy_ticks_a, r.attributed_policy_ours,
                  r.attributed_tracker_ours,
                  r.attributed_policy_ours + r.attributed_tracker_ours == 0 ? "PASS" : "MISS");
      handoff::bench::print_our_allocation_stacks(stdout);
    } else {
      std::printf("  allocations by whom: not attributed (libonnxruntime not found in the process)\n");
    }
    print_stats("stage: observation build", r.stage_obs);
    print_stats("stage: inference (Session::Run)", r.stage_inference);
    print_stats("stage: action processing", r.stage_action);
    if (r.cop_enabled) print_stats("stage: CoP filter", r.stage_cop);
    print_stats("stage: tracker (policy tick)", r.stage_tracker);
    print_stats("stage: fault monitor (policy tick)", r.stage_monitor);
    print_stats("stage: tracker (tracker-only tick)", r.stage_tracker_only);
    print_stats("stage: fault monitor (tracker-only tick)", r.stage_monitor_only);
    if (contract.is_composite()) {
      print_stats("stage: composite IK + feed-forward (walking)", r.stage_wbc_walking);
      print_stats("stage: composite IK + stance (z 0.60)", r.stage_wbc_stance);
      std::printf("  composite: target IK + stance p99 <= 20 us: %s; allocations on %ld stance tracker ticks: %ld\n",
                  r.stage_wbc_stance.p99 <= 20.0 ? "PASS" : "MISS", r.stance_ticks, r.stance_allocs_total);
    }
    print_stats("50 Hz loop |period - 20 ms|", r.jitter_abs);
    print_stats("50 Hz loop wake latency", r.wake_latency);
    std::printf("  50 Hz loop overruns %lld over %.1f s; hypervisor steal on cpu %d: %.0f ms\n",
                static_cast<long long>(r.overruns), opt.jitter_seconds, r.cpu, r.steal_ms);

    if (!opt.json.empty()) {
      std::ostringstream j;
      j << "{\n  \"policy\": \"" << contract.name << "\", \"policy_path\": \"" << opt.policy << "\",\n"
        << "  \"input_dim\": " << bare.input_dim() << ", \"output_dim\": " << bare.output_dim()
        << ", \"decimation\": " << decimation << ", \"iterations\": " << opt.iterations
        << ", \"jitter_seconds\": " << opt.jitter_seconds << ",\n"
        << "  \"cpu\": " << r.cpu << ", \"pinned\": " << (r.pinned ? "true" : "false")
        << ", \"sched_fifo\": " << (r.fifo ? "true" : "false") << ",\n"
        << "  \"policy_tick_us\": " << stats_json(r.policy_tick) << ",\n"
        << "  \"tracker_tick_us\": " << stats_json(r.tracker_tick) << ",\n"
        << "  \"raw_inference_us\": " << stats_json(r.raw_inference) << ",\n"
        << "  \"tick_over_inference_p50\": " << ratio << ",\n"
        << "  \"overhead_per_tick_us\": " << stats_json(r.overhead_per_tick) << ",\n"
        << "  \"overhead_direct_us\": " << stats_json(r.overhead_direct) << ",\n"
        << "  \"stage_obs_us\": " << stats_json(r.stage_obs) << ",\n"
        << "  \"stage_inference_us\": " << stats_json(r.stage_inference) << ",\n"
        << "  \"stage_wbc_walking_us\": " << stats_json(r.stage_wbc_walking) << ",\n"
        << "  \"stage_wbc_stance_us\": " << stats_json(r.stage_wbc_stance) << ",\n"
        << "  \"cop_filter\": " << (r.cop_enabled ? "true" : "false") << ",\n"
        << "  \"stage_action_us\": " << stats_json(r.stage_action) << ",\n"
        << "  \"stage_cop_us\": " << stats_json(r.stage_cop) << ",\n"
        << "  \"stage_tracker_us\": " << stats_json(r.stage_tracker) << ",\n"
        << "  \"stage_monitor_us\": " << stats_json(r.stage_monitor) << ",\n"
        << "  \"stage_tracker_only_us\": " << stats_json(r.stage_tracker_only) << ",\n"
        << "  \"stage_monitor_only_us\": " << stats_json(r.stage_monitor_only) << ",\n"
        << "  \"allocations\": {\"tracker_ticks\": " << r.tracker_ticks << ", \"tracker_ticks_total\": "
        << r.tracker_ticks_allocs_total << ", \"tracker_per_tick\": " << r.tracker_ticks_allocs_per_tick
        << ", \"policy_tick_mean\": " << r.policy_tick_allocs_mean << ", \"policy_tick_max\": "
        << r.policy_tick_allocs_max << ", \"ort_run_mean\": " << r.ort_run_allocs_mean
        << ", \"ort_run_max\": " << r.ort_run_allocs_max << ", \"attributed\": " << (r.attribution ? "true" : "false")
        << ", \"attributed_policy_ticks\": " << r.attributed_policy_ticks
        << ", \"attributed_tracker_ticks\": " << r.attributed_tracker_ticks
        << ", \"policy_tick_ort_mean\": " << static_cast<double>(r.attributed_policy_ort) / policy_ticks_a
        << ", \"ours_policy_ticks_total\": " << r.attributed_policy_ours
        << ", \"ours_tracker_ticks_total\": " << r.attributed_tracker_ours
        << ", \"ours_per_policy_tick\": "
        << (r.attribution ? static_cast<double>(r.attributed_policy_ours) / policy_ticks_a
                          : r.policy_tick_allocs_mean - r.ort_run_allocs_mean)
        << ", \"obs_action_total\": " << r.direct_allocs_total << "},\n"
        << "  \"jitter_abs_us\": " << stats_json(r.jitter_abs) << ",\n"
        << "  \"period_us\": " << stats_json(r.period) << ",\n"
        << "  \"wake_latency_us\": " << stats_json(r.wake_latency) << ",\n"
        << "  \"overruns\": " << r.overruns << ", \"steal_ms\": " << r.steal_ms << "\n}\n";
      std::ofstream out(opt.json);
      out << j.str();
      if (!out) {
        std::fprintf(stderr, "handoff-bench: cannot write %s\n", opt.json.c_str());
        return 1;
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "handoff-bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
