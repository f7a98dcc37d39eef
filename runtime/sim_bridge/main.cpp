// handoff-sim-bridge: MuJoCo physics speaking the robot's side of the link: the LCM
// messages (--transport lcm) or the G1's own unitree_hg DDS topics rt/lowstate /
// rt/lowcmd with CRC (--transport dds; domain, interface and mode_machine from the
// config's transport.dds), so the runtime drives it exactly as the robot.
//
//   handoff-sim-bridge --scene build/scene/g1_scene.xml --robot config/robots/g1_29dof.yaml
//                      [--config config/runtime/sim.yaml] [--transport lcm|dds] [--lcm-url URL] [--lockstep]
//                      [--physics-hz 500] [--duration S] [--band] [--height-offset M]
//                      [--command-timeout-ms 50] [--reply-timeout S]
//                      [--drop-rate P] [--delay-ms D] [--seed N] [--nan-at S --nan-count N]
//                      [--corrupt-crc-at S --corrupt-crc-count N] [--controller-loss-ms W]
//
// Fault injection (deterministic for a seed; windows in sim seconds): --drop-rate
// withholds that fraction of the states, --delay-ms delivers every state D ms late
// (the state of tick k - D/2 ms is published at tick k), --nan-at puts NaN in q[0]
// of N states, --corrupt-crc-at sends N LowStates with a wrong CRC (--transport
// dds). A state the bridge knows will not be answered is not waited for in lockstep:
// physics steps on with the held command, and the motor drivers' command timeout
// (--command-timeout-ms, of sim time) damps as on the robot. --controller-loss-ms W
// (lockstep): once the runtime has answered, a reply missing for W ms of wall time
// means the controller is gone: the bridge steps on without waiting (drivers hold,
// then damp) until a reply comes back.
//
// Free-running: robot_state_t at 500 Hz paced in real time on absolute deadlines; the
// latest joint command is held, and after --command-timeout-ms without one the
// drivers damp. Lockstep: publish the state for tick k, block until the
// joint_command_t for tick k arrives, apply, step, publish k+1 — as fast as possible.
// Over DDS, LowCmd.reserve[0] carries the tick a lockstep reply answers; LowCmds with a
// bad CRC are ignored, as the motor drivers do. LCM stays the operator link.
// Operator topic (sim only): "sim_reset", "push" (args: force xyz N, duration s),
// "band_on", "band_off".
// Grippers (sim only): gripper_t on --gripper-topic (default HANDOFF_GRIPPER) opens/closes
// each hand's grasp constraint (MujocoSim::set_gripper); in a scene with graspable objects
// a sim_objects_t (grippers, held objects, object poses) goes out on --objects-topic
// (default HANDOFF_SIM_OBJECTS) before every robot_state_t. They are options rather than
// runtime-YAML topics because the runtime validates that section and never uses them.
// Exit codes: 0 done, 1 runtime failure, 2 bad arguments/config.
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <vector>
#include <algorithm>
#include <memory>
#include <optional>
#include <chrono>
#include <string>
#include <thread>

#include "common/command_line.hpp"
#include "common/log.hpp"
#include "common/robot_config.hpp"
#include "common/version.hpp"
#include "loop/rate_loop.hpp"
#include "runtime_file/runtime_file.hpp"
#include "sim_bridge/mujoco_sim.hpp"
#include "handoff_lcm/gripper_t.hpp"
#include "handoff_lcm/sim_objects_t.hpp"
#include "transport/lcm/lcm_link.hpp"
#if HANDOFF_WITH_DDS
#include "transport/dds/dds_lcm_wait.hpp"
#include "transport/dds/dds_link.hpp"
#endif

namespace {

using handoff::lcm_transport::LcmLink;

std::atomic<bool> g_stop_requested{false};
void on_signal(int) { g_stop_requested.store(true); }

constexpr double kControlRateHz = 500.0;  // the tracker rate the robot_state_t stream runs at

struct Options {
  std::string scene_path, robot_path, config_path;
  std::optional<std::string> lcm_url;
  std::string transport = "lcm";
  std::string gripper_topic = "HANDOFF_GRIPPER", objects_topic = "HANDOFF_SIM_OBJECTS";
  bool lockstep = false;
  double physics_hz = 500.0;
  double duration_s = 0.0;  // sim time; 0 = until stopped
  bool band = false;
  double height_offset = 0.0;
  double command_timeout_ms = 50.0;
  double reply_timeout_s = 30.0;
  // Fault injection (all off by default).
  double drop_rate = 0.0, delay_ms = 0.0;
  uint64_t seed = 1;
  double nan_at_s = -1.0, corrupt_crc_at_s = -1.0;
  int nan_count = 0, corrupt_crc_count = 0;
  double controller_loss_ms = 0.0;
  bool faults() const {
    return drop_rate > 0.0 || delay_ms > 0.0 || nan_count > 0 || corrupt_crc_count > 0 || controller_loss_ms > 0.0;
  }
};

void print_usage(FILE* out) {
  std::fprintf(out,
               "usage: handoff-sim-bridge --scene SCENE_XML --robot ROBOT_YAML [--config RUNTIME_YAML]\n"
               "                          [--transport lcm|dds] [--lcm-url URL] [--lockstep] [--physics-hz 500] [--duration S] [--band]\n"
               "                          [--height-offset M] [--command-timeout-ms 50] [--reply-timeout S]\n"
               "                          [--gripper-topic HANDOFF_GRIPPER] [--objects-topic HANDOFF_SIM_OBJECTS]\n"
               "       handoff-sim-bridge --version\n"
               "  --config: a runtime YAML, validated whole as handoff-runtime does; it supplies topic names and\n"
               "  the LCM URL (defaults: the HANDOFF_* topics, udpm ttl=0);\n"
               "  with --transport dds also transport.dds (domain, interface, peers, mode_machine).\n"
               "  Generate the scene with: python -m handoff_tools.sim.scene --robot ROBOT_YAML --out SCENE_XML\n");
}

bool parse_args(int argc, char** argv, Options* options) {
  handoff::CommandLine line;
  int64_t seed = static_cast<int64_t>(options->seed);
  line.text("--scene", &options->scene_path)
      .text("--robot", &options->robot_path)
      .text("--config", &options->config_path)
      .choice("--transport", &options->transport, {"lcm", "dds"})
      .text("--lcm-url", &options->lcm_url)
      .text("--gripper-topic", &options->gripper_topic)
      .text("--objects-topic", &options->objects_topic)
      .number("--physics-hz", &options->physics_hz, 1.0)
      .number("--duration", &options->duration_s, 0.0)
      .number("--height-offset", &options->height_offset)
      .number("--command-timeout-ms", &options->command_timeout_ms, 0.0)
      .number("--reply-timeout", &options->reply_timeout_s, 0.0)
      .number("--drop-rate", &options->drop_rate, 0.0, 1.0)
      .number("--delay-ms", &options->delay_ms, 0.0, 1000.0)
      .integer("--seed", &seed, 0)
      .number("--nan-at", &options->nan_at_s)
      .number("--corrupt-crc-at", &options->corrupt_crc_at_s)
      .number("--controller-loss-ms", &options->controller_loss_ms, 0.0)
      .integer("--nan-count", &options->nan_count, 0)
      .integer("--corrupt-crc-count", &options->corrupt_crc_count, 0)
      .flag("--lockstep", &options->lockstep)
      .flag("--band", &options->band)
      .required("--scene")
      .required("--robot");
  switch (line.parse(argc, argv)) {
    case handoff::CommandLine::Result::kHelp:
      print_usage(stdout);
      std::exit(0);
    case handoff::CommandLine::Result::kVersion:
      handoff::print_version(stdout, "handoff-sim-bridge");
      std::exit(0);
    case handoff::CommandLine::Result::kError:
      std::fprintf(stderr, "[sim-bridge] %s\n", line.error().c_str());
      return false;
    case handoff::CommandLine::Result::kOk:
      break;
  }
  options->seed = static_cast<uint64_t>(seed);
  if (options->drop_rate >= 1.0) {   // every message dropped is no simulation
    std::fprintf(stderr, "[sim-bridge] --drop-rate must be in [0, 1)\n");
    return false;
  }
  if (options->corrupt_crc_count > 0 && options->transport != "dds") {
    std::fprintf(stderr, "[sim-bridge] --corrupt-crc-at needs --transport dds (LCM messages have no CRC)\n");
    return false;
  }
  if (options->nan_count > 0 && options->nan_at_s < 0.0) options->nan_at_s = 0.0;
  if (options->corrupt_crc_count > 0 && options->corrupt_crc_at_s < 0.0) options->corrupt_crc_at_s = 0.0;
  if (options->scene_path.empty() || options->robot_path.empty()) {
    std::fprintf(stderr, "[sim-bridge] --scene and --robot are required\n");
    return false;
  }
  return true;
}

#if HANDOFF_WITH_DDS
using DdsLinkPtr = handoff::dds_transport::DdsLink*;
#else
using DdsLinkPtr = void*;
#endif

class Bridge {
 public:
  // `dds` set: states and joint commands go over DDS, LCM carries operator requests.
  Bridge(handoff::MujocoSim& sim, LcmLink& link, DdsLinkPtr dds, const Options& options)
      : sim_(sim), link_(link), dds_(dds), options_(options) {
    state_.resize(sim.num_joints());
    link.on_operator([this](const handoff::lcm_transport::OperatorMessage& message) { on_operator(message); });
    // On the link's own LCM instance: one socket, so a gripper_t sent before a command_t
    // is applied before the joint command that command_t causes (lockstep replays).
    link.lcm().subscribe(options.gripper_topic, &Bridge::on_gripper, this);
    prepare_objects();
#if HANDOFF_WITH_DDS
    if (dds_) {
      dds_->on_joint_command([this](const handoff::JointCommand& command, uint32_t tick_echo) {
        on_joint_command(command, tick_echo);
      });
      return;
    }
#endif
    link.on_joint_command([this](const handoff::JointCommand& command) {
      on_joint_command(command, static_cast<uint32_t>(command.tick));
    });
  }

  // Publishes the tick's state through the fault injection; false when the state
  // will not be answered (withheld, corrupted or NaN), so lockstep does not wait.
  bool publish_state() {
    publish_objects();
    sim_.state(&state_);
    const handoff::RobotState* out = &state_;
    if (delay_ticks_ > 0) {
      const int64_t k = sim_.tick();
      if (first_tick_ < 0) first_tick_ = k;
      history_[k % history_.size()] = state_;  // same sizes: no allocation
      out = &history_[std::max<int64_t>(k - delay_ticks_, first_tick_) % history_.size()];
    }
    published_tick_ = out->tick;
    const double t = static_cast<double>(sim_.time_ns()) * 1e-9;
    if (options_.drop_rate > 0.0 && uniform() < options_.drop_rate) {
      ++injected_drops_;
      return false;
    }
    const double period = 1.0 / kControlRateHz;
    const bool nan = options_.nan_count > 0 && t >= options_.nan_at_s - 1e-9 &&
                     t < options_.nan_at_s + options_.nan_count * period - 1e-9;
    const bool corrupt = options_.corrupt_crc_count > 0 && t >= options_.corrupt_crc_at_s - 1e-9 &&
                         t < options_.corrupt_crc_at_s + options_.corrupt_crc_count * period - 1e-9;
    last_out_ = out;
    if (nan) {
      nan_state_ = *out;
      nan_state_.q[0] = std::numeric_limits<double>::quiet_NaN();
      out = &nan_state_;
      ++injected_nan_;
    }
    if (corrupt) ++injected_crc_;
#if HANDOFF_WITH_DDS
    if (dds_) {
      dds_->publish_robot_state(*out, corrupt);
      // Lockstep does not wait on an unanswerable state, so without a pause the next
      // states would overwrite it in the runtime's keep-last reader before it is read;
      // on the robot they come 2 ms apart. Sim-only, and only while injecting.
      if (corrupt && options_.lockstep) std::this_thread::sleep_for(std::chrono::milliseconds(2));
      // Mirrored on LCM (with the sim's ground truth) for the log, the report and
      // `handoff sim`'s clock; the runtime reads its states from DDS only.
      link_.publish_robot_state(state_, sim_.base_position(), sim_.base_linear_velocity());
      return !(nan || corrupt);
    }
#endif
    link_.publish_robot_state(*out, sim_.base_position(), sim_.base_linear_velocity());
    return !(nan || corrupt);
  }

  // The last answerable state again (a lockstep re-offer), without new fault draws.
  void republish() {
    const handoff::RobotState& out = last_out_ ? *last_out_ : state_;
#if HANDOFF_WITH_DDS
    if (dds_) {
      dds_->publish_robot_state(out);
      return;
    }
#endif
    link_.publish_robot_state(out, sim_.base_position(), sim_.base_linear_velocity());
  }

  // One wait over the command link and the operator link (transport/dds/dds_lcm_wait).
  int handle(int timeout_ms) {
#if HANDOFF_WITH_DDS
    if (dds_) return handoff::transport::wait_dds_and_lcm(*dds_, link_, timeout_ms, [this] { check_single_controller(); });
#endif
    return link_.handle(timeout_ms);
  }
  int handle_pending() {
#if HANDOFF_WITH_DDS
    if (dds_) {
      const int n = handoff::transport::drain_dds_and_lcm(*dds_, link_);
      check_single_controller();
      return n;
    }
#endif
    return link_.handle_pending();
  }

  bool finished() const {
    return options_.duration_s > 0.0 && static_cast<double>(sim_.time_ns()) * 1e-9 >= options_.duration_s - 1e-9;
  }

  void report(const char* prefix) {
    const auto pos = sim_.base_position();
    std::fprintf(stderr,
                 "[sim-bridge] %st=%.2f s tick %lld pelvis (%.3f, %.3f, %.3f) m%s%s; commands %lld, stale %lld, "
                 "dropped %lld\n",
                 prefix, static_cast<double>(sim_.time_ns()) * 1e-9, static_cast<long long>(sim_.tick()), pos[0],
                 pos[1], pos[2], sim_.band_enabled() ? ", band on" : "",
                 sim_.command_timed_out() ? ", damping (no command)" : "",
                 static_cast<long long>(commands()), static_cast<long long>(stale_commands_),
                 static_cast<long long>(dropped()));
  }

  int run_free() {
    handoff::RateLoop loop(kControlRateHz);
    publish_state();
    loop.start();
    int64_t last_report_ns = handoff::monotonic_ns();
    while (!g_stop_requested.load() && !finished()) {
      const handoff::RateLoop::Tick tick = loop.wait();
      if (handle_pending() < 0 && !g_stop_requested.load()) {
        std::fprintf(stderr, "[sim-bridge] receive failed\n");
        return 1;
      }
      sim_.step();
      publish_state();
      if (tick.time_ns - last_report_ns >= 5'000'000'000LL) {
        report("");
        last_report_ns = tick.time_ns;
      }
    }
    report("stopped: ");
    print_checksum();
    std::fprintf(stderr, "[sim-bridge] %s\n", loop.report().c_str());
    return 0;
  }

  int run_lockstep() {
    const int64_t report_every = static_cast<int64_t>(kControlRateHz * 5);
    while (!g_stop_requested.load() && !finished()) {
      reply_received_ = false;
      const bool answerable = publish_state();
      awaiting_tick_ = published_tick_;
      if (!answerable || controller_lost_) {
        // Nothing to wait for: the drivers hold the last command (and damp after
        // their timeout). A reply that still comes is taken.
        if (handle_pending() < 0 && !g_stop_requested.load()) return 1;
        if (controller_lost_ && reply_received_) {
          controller_lost_ = false;
          std::fprintf(stderr, "[sim-bridge] lockstep: the controller answers again (tick %lld)\n",
                       static_cast<long long>(awaiting_tick_));
        }
        sim_.step();
        if (sim_.tick() % report_every == 0) report("");
        continue;
      }
      const int64_t wait_start = handoff::monotonic_ns();
      int64_t last_resend = wait_start;
      bool warned = false;
      while (!reply_received_) {
        if (g_stop_requested.load()) break;
        const int status = handle(100);
        if (status < 0 && !g_stop_requested.load()) {
          std::fprintf(stderr, "[sim-bridge] receive failed\n");
          return 1;
        }
        if (reply_received_) break;
        const int64_t now = handoff::monotonic_ns();
        if (options_.controller_loss_ms > 0.0 && controller_seen_ &&
            now - wait_start > static_cast<int64_t>(options_.controller_loss_ms * 1e6)) {
          controller_lost_ = true;
          std::fprintf(stderr,
                       "[sim-bridge] lockstep: no joint command for tick %lld within %.0f ms: the controller is "
                       "gone; stepping on, the drivers hold the last command and damp after %.0f ms\n",
                       static_cast<long long>(awaiting_tick_), options_.controller_loss_ms,
                       options_.command_timeout_ms);
          break;
        }
        if (now - wait_start > static_cast<int64_t>(options_.reply_timeout_s * 1e9)) {
          std::fprintf(stderr,
                       "[sim-bridge] lockstep: no joint command for tick %lld within %.0f s; is handoff-runtime "
                       "running with --lockstep on the same transport (LCM URL and topics / DDS domain)?\n",
                       static_cast<long long>(awaiting_tick_), options_.reply_timeout_s);
          return 1;
        }
        // DDS readers keep one sample best-effort: re-offer sooner than over LCM.
        if (now - last_resend >= (dds_ ? 200'000'000LL : 1'000'000'000LL)) {
          // The runtime may have subscribed after the first publish: offer the state again
          // (it answers a repeated tick without a second update).
          if (!warned) {
            std::fprintf(stderr, "[sim-bridge] lockstep: waiting for the joint_command of tick %lld ...\n",
                         static_cast<long long>(awaiting_tick_));
            warned = true;
          }
          republish();
          last_resend = now;
        }
      }
      if (!reply_received_ && !controller_lost_) break;
      if (reply_received_) controller_seen_ = true;
      sim_.step();
      if (sim_.tick() % report_every == 0) report("");
    }
    report("stopped: ");
    print_checksum();
    return 0;
  }

  // Full-precision fingerprint of the final physics state: equal across lockstep runs.
  void print_checksum() {
    double sum = 0.0;
    for (int i = 0; i < sim_.model()->nq; ++i) sum += (i + 1) * sim_.data()->qpos[i];
    for (int i = 0; i < sim_.model()->nv; ++i) sum += (i + 1) * 1e-3 * sim_.data()->qvel[i];
    std::fprintf(stderr, "[sim-bridge] final state checksum %.17g at tick %lld\n", sum,
                 static_cast<long long>(sim_.tick()));
  }

 private:
  int64_t commands() const {
#if HANDOFF_WITH_DDS
    if (dds_) return dds_->stats().commands;
#endif
    return link_.stats().joint_commands;
  }
  int64_t dropped() const {
#if HANDOFF_WITH_DDS
    if (dds_) return dds_->stats().dropped() + link_.stats().dropped();
#endif
    return link_.stats().dropped();
  }

  // Two rt/lowcmd writers means two controllers fighting over the motors: say so
  // loudly (the robot would obey both). Checked about once a second.
  void check_single_controller() {
#if HANDOFF_WITH_DDS
    if (dds_ && (++checks_ % 500) == 0) {
      const int writers = dds_->lowcmd_writers();
      if (writers > 1 && !warned_writers_) {
        std::fprintf(stderr, "[sim-bridge] FATAL misconfiguration: %d processes publish rt/lowcmd\n", writers);
        warned_writers_ = true;
      }
    }
#endif
  }

  void on_joint_command(const handoff::JointCommand& command, uint32_t tick_echo) {
    if (options_.lockstep) {
      // Only the answer to the state just published moves the sim; late or repeated
      // replies (to re-offered states) are ignored. DDS echoes 32 bits of the tick.
      if (tick_echo != static_cast<uint32_t>(awaiting_tick_) || reply_received_) {
        ++stale_commands_;
        return;
      }
      reply_received_ = true;
    }
    sim_.apply(command);
    ++applied_;
  }

  void on_gripper(const lcm::ReceiveBuffer*, const std::string&, const handoff_lcm::gripper_t* message) {
    for (int h = 0; h < 2; ++h) {
      const bool close = h == 0 ? message->close_left : message->close_right;
      if (close != sim_.gripper_closed(h)) {
        sim_.set_gripper(h, close);
        std::fprintf(stderr, "[sim-bridge] %s gripper %s at tick %lld\n", h == 0 ? "left" : "right",
                     close ? "closed" : "opened", static_cast<long long>(sim_.tick()));
      }
    }
  }

  void prepare_objects() {
    const auto& bodies = sim_.graspable_bodies();
    objects_.num_objects = static_cast<int32_t>(bodies.size());
    objects_.names.clear();
    for (int body : bodies) objects_.names.push_back(mj_id2name(sim_.model(), mjOBJ_BODY, body));
    objects_.pose.assign(bodies.size(), std::vector<double>(7, 0.0));
  }

  void publish_objects() {
    const auto& bodies = sim_.graspable_bodies();
    if (bodies.empty()) return;  // a scene without objects keeps the plain robot link
    const mjData* d = sim_.data();
    for (size_t k = 0; k < bodies.size(); ++k) {
      std::copy(d->xpos + 3 * bodies[k], d->xpos + 3 * bodies[k] + 3, objects_.pose[k].begin());
      std::copy(d->xquat + 4 * bodies[k], d->xquat + 4 * bodies[k] + 4, objects_.pose[k].begin() + 3);
    }
    objects_.utime = sim_.time_ns() / 1000;
    objects_.tick = sim_.tick();
    for (int h = 0; h < 2; ++h) {
      objects_.closed[h] = sim_.gripper_closed(h);
      objects_.held[h] = sim_.held_name(h);
      if (objects_.held[h] != held_before_[h]) {
        std::fprintf(stderr, "[sim-bridge] %s hand %s at tick %lld\n", h == 0 ? "left" : "right",
                     objects_.held[h].empty() ? ("released " + held_before_[h]).c_str()
                                              : ("grasped " + objects_.held[h]).c_str(),
                     static_cast<long long>(sim_.tick()));
        held_before_[h] = objects_.held[h];
      }
    }
    link_.lcm().publish(options_.objects_topic, &objects_);
  }

  void on_operator(const handoff::lcm_transport::OperatorMessage& message) {
    const std::string& request = message.request;
    if (request == "sim_reset") {
      sim_.reset(options_.height_offset);
      report("reset: ");
    } else if (request == "push") {
      sim_.push({message.args[0], message.args[1], message.args[2]}, message.args[3]);
      std::fprintf(stderr, "[sim-bridge] push (%.1f, %.1f, %.1f) N for %.3f s\n", message.args[0], message.args[1],
                   message.args[2], message.args[3]);
    } else if (request == "band_on" || request == "band_off") {
      sim_.set_band(request == "band_on");
      std::fprintf(stderr, "[sim-bridge] elastic band %s\n", request == "band_on" ? "on" : "off");
    }
    // Controller requests (start, damp, ...) share the topic and are the runtime's.
  }

  handoff::MujocoSim& sim_;
  LcmLink& link_;
  DdsLinkPtr dds_ = nullptr;
  const Options& options_;
  int64_t checks_ = 0;
  bool warned_writers_ = false;
  handoff::RobotState state_;
  handoff_lcm::sim_objects_t objects_;
  std::string held_before_[2];
  // Fault injection.
  double uniform() {  // splitmix64: the same sequence for a seed on every platform
    uint64_t z = (rng_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
  }
 public:
  void configure_faults() {
    rng_ = options_.seed;
    delay_ticks_ = static_cast<int64_t>(std::llround(options_.delay_ms * 1e-3 * kControlRateHz));
    if (delay_ticks_ > 0) history_.assign(delay_ticks_ + 1, state_);
    nan_state_ = state_;
    if (options_.faults()) {
      std::fprintf(stderr,
                   "[sim-bridge] fault injection: drop %.0f %% of states, delay %.0f ms (%lld ticks), seed %llu%s%s%s\n",
                   options_.drop_rate * 100.0, options_.delay_ms, static_cast<long long>(delay_ticks_),
                   static_cast<unsigned long long>(options_.seed), options_.nan_count > 0 ? ", NaN states" : "",
                   options_.corrupt_crc_count > 0 ? ", corrupted CRCs" : "",
                   options_.controller_loss_ms > 0.0 ? ", controller-loss detection" : "");
    }
  }
  void report_faults() const {
    if (!options_.faults()) return;
    std::fprintf(stderr,
                 "[sim-bridge] fault injection: %lld states dropped, %lld NaN, %lld bad CRC, %lld commands applied%s\n",
                 static_cast<long long>(injected_drops_), static_cast<long long>(injected_nan_),
                 static_cast<long long>(injected_crc_), static_cast<long long>(applied_),
                 sim_.command_timed_out() ? "; drivers damping (no command)" : "");
  }
 private:
  uint64_t rng_ = 1;
  int64_t delay_ticks_ = 0, first_tick_ = -1, published_tick_ = 0;
  std::vector<handoff::RobotState> history_;
  handoff::RobotState nan_state_;
  const handoff::RobotState* last_out_ = nullptr;
  int64_t injected_drops_ = 0, injected_nan_ = 0, injected_crc_ = 0, applied_ = 0;
  bool controller_seen_ = false, controller_lost_ = false;
  int64_t awaiting_tick_ = -1;
  bool reply_received_ = false;
  int64_t stale_commands_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  handoff::logging::set_tag("bridge");
  Options options;
  if (!parse_args(argc, argv, &options)) {
    print_usage(stderr);
    return 2;
  }

  std::unique_ptr<handoff::MujocoSim> sim;
  handoff::RuntimeFile config;  // without --config: the defaults (HANDOFF_* topics, the default URL)
  try {
    if (!options.config_path.empty()) config = handoff::RuntimeFile::load(options.config_path);
    const handoff::RobotConfig robot = handoff::RobotConfig::load(options.robot_path);
    handoff::MujocoSimOptions sim_options;
    sim_options.scene_xml = options.scene_path;
    sim_options.control_rate_hz = kControlRateHz;
    sim_options.physics_rate_hz = options.physics_hz;
    // Lockstep answers every tick, so a timeout could only fire spuriously.
    // With fault injection the drivers' timeout stays on: unanswered states happen.
    sim_options.command_timeout_s = options.lockstep && !options.faults() ? 0.0 : options.command_timeout_ms * 1e-3;
    sim = std::make_unique<handoff::MujocoSim>(robot, sim_options);
    sim->reset(options.height_offset);
    sim->set_band(options.band);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "[sim-bridge] %s\n", e.what());
    return 2;
  }
  const std::string url = options.lcm_url.value_or(config.transport.url);

  std::unique_ptr<LcmLink> link;
  try {
    link = std::make_unique<LcmLink>(url, config.topics, handoff::lcm_transport::LinkRole::kRobot, sim->num_joints());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "[sim-bridge] %s\n", e.what());
    return 1;
  }

#if HANDOFF_WITH_DDS
  std::unique_ptr<handoff::dds_transport::DdsLink> dds;
  if (options.transport == "dds") {
    try {
      if (options.config_path.empty()) throw handoff::ConfigError("--transport dds needs --config (transport.dds)");
      const handoff::dds_transport::DdsConfig& dds_config = config.transport.dds;
      dds = std::make_unique<handoff::dds_transport::DdsLink>(dds_config, handoff::dds_transport::DdsRole::kRobot,
                                                              sim->num_joints());
      std::fprintf(stderr, "[sim-bridge] DDS %s / %s, mode_machine %d, %s\n", dds_config.lowstate_topic.c_str(),
                   dds_config.lowcmd_topic.c_str(), dds_config.mode_machine, dds_config.describe().c_str());
    } catch (const handoff::ConfigError& e) {
      std::fprintf(stderr, "[sim-bridge] configuration error: %s\n", e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "[sim-bridge] DDS: %s\n", e.what());
      return 1;
    }
  }
  DdsLinkPtr dds_ptr = dds.get();
#else
  if (options.transport == "dds") {
    std::fprintf(stderr, "[sim-bridge] this build has no DDS transport (install cyclonedds-dev and rebuild)\n");
    return 2;
  }
  DdsLinkPtr dds_ptr = nullptr;
#endif

  struct sigaction action {};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  std::fprintf(stderr, "[sim-bridge] %s: %d joints, physics %.0f Hz (%d substeps), %s on %s%s\n",
               options.scene_path.c_str(), sim->num_joints(), options.physics_hz, sim->substeps(),
               options.lockstep ? "lockstep" : "free-running", url.c_str(), options.band ? ", band on" : "");
  Bridge bridge(*sim, *link, dds_ptr, options);
  bridge.configure_faults();
  const int rc = options.lockstep ? bridge.run_lockstep() : bridge.run_free();
  bridge.report_faults();
  return rc;
}
