// handoff-runtime: the deployed controller process. Reads robot states from the robot
// link, runs the Controller at the tracker rate and publishes joint commands,
// telemetry and safety events (runtime_loop.hpp). The robot link is LCM
// (transport.kind: lcm, the sim bridge's own messages) or the robot's unitree_hg DDS
// (transport.kind: dds: the G1, or handoff-sim-bridge --transport dds); LCM is always
// the planner, operator and telemetry link.
//
//   handoff-runtime --config config/runtime/sim.yaml [--policy PATH] [--robot PATH]
//                   [--lcm-url URL] [--lockstep] [--duration S] [--auto-start]
//
// Exit codes: 0 normal (incl. SIGINT/SIGTERM), 1 runtime/transport failure,
// 2 bad arguments or configuration (nothing is published).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "common/command_line.hpp"
#include "common/robot_config.hpp"
#include "common/version.hpp"
#include "contract/policy_contract.hpp"
#include "controller/controller.hpp"
#include "runtime_loop.hpp"
#include "service.hpp"
#include "common/log.hpp"
#include "transport/lcm/lcm_link.hpp"
#include "transport/lcm/lcm_robot_link.hpp"
#if HANDOFF_WITH_DDS
#include "transport/dds/dds_link.hpp"
#include "transport/dds/dds_robot_link.hpp"
#endif

namespace {

using handoff::lcm_transport::LcmLink;
using handoff::service::Service;

struct Options {
  std::string config_path;
  std::optional<std::string> policy_path, robot_path, lcm_url;
  bool lockstep_flag = false;
  bool lockstep_command = false;
  double duration_s = 0.0;  // 0 = until stopped
  bool auto_start = false;
  // Bench mode: LowState received -> LowCmd sent latency and writer period, as JSON.
  std::string latency_out;
};

void print_usage(FILE* out) {
  std::fprintf(out,
               "usage: handoff-runtime --config RUNTIME_YAML [--policy PATH] [--robot PATH] [--lcm-url URL]\n"
               "                       [--lockstep [--lockstep-command]] [--duration S] [--auto-start] [--latency-out FILE.json]\n"
               "       handoff-runtime --version\n"
               "  Relative paths in the YAML: against <prefix>/share/handoff for an installed binary,\n"
               "  else the current directory (the repo root); --policy/--robot: the current directory.\n"
               "  Signals: SIGINT/SIGTERM damp and stop; SIGHUP reloads controller.command_timeout_s,\n"
               "  controller.command_decay_s, log.level and log.status_interval_s (the rest needs a restart).\n"
               "  Under systemd (Type=notify): READY=1 once the robot link is up, WATCHDOG=1 from the loop.\n");
}

bool parse_args(int argc, char** argv, Options* options) {
  handoff::CommandLine line;
  line.text("--config", &options->config_path)
      .text("--policy", &options->policy_path)
      .text("--robot", &options->robot_path)
      .text("--lcm-url", &options->lcm_url)
      .number("--duration", &options->duration_s, 0.0)
      .text("--latency-out", &options->latency_out)
      .flag("--lockstep", &options->lockstep_flag)
      .flag("--lockstep-command", &options->lockstep_command)
      .flag("--auto-start", &options->auto_start)
      .required("--config");
  switch (line.parse(argc, argv)) {
    case handoff::CommandLine::Result::kHelp:
      print_usage(stdout);
      std::exit(0);
    case handoff::CommandLine::Result::kVersion:
      handoff::print_version(stdout, "handoff-runtime");
      std::exit(0);
    case handoff::CommandLine::Result::kError:
      HLOG_ERR("%s", line.error().c_str());
      return false;
    case handoff::CommandLine::Result::kOk:
      break;
  }
  return true;
}


// The controller, configured from the files; returns the exit code on failure.
int configure(const Options& options, const handoff::RuntimeFile& file, handoff::Controller* controller) {
  try {
    const handoff::RobotConfig robot = handoff::RobotConfig::load(options.robot_path.value_or(file.robot_path));
    const handoff::PolicyContract contract =
        handoff::PolicyContract::load(options.policy_path.value_or(file.policy_path));
    controller->configure(robot, contract, file.controller);
  } catch (const handoff::ContractError& e) {
    HLOG_ERR("policy contract error: %s", e.what());
    return 2;
  } catch (const handoff::ConfigError& e) {
    HLOG_ERR("configuration error: %s", e.what());
    return 2;
  } catch (const std::exception& e) {
    HLOG_ERR("cannot configure the controller: %s", e.what());
    return 2;
  }
  return 0;
}

// The links the controller talks over: LCM always, DDS for transport.kind: dds.
struct Links {
  std::unique_ptr<LcmLink> lcm;
#if HANDOFF_WITH_DDS
  std::unique_ptr<handoff::dds_transport::DdsLink> dds;
#endif
  std::unique_ptr<handoff::transport::RobotLink> robot;
};

// Opens the links; returns the exit code on failure.
int open_links(const Options& options, const handoff::RuntimeFile& file, const handoff::Controller& controller,
               bool lockstep, Links* links) {
  const int num_joints = controller.robot().num_joints();
  try {
    links->lcm = std::make_unique<LcmLink>(options.lcm_url.value_or(file.transport.url), file.topics,
                                           handoff::lcm_transport::LinkRole::kController, num_joints);
  } catch (const std::exception& e) {
    HLOG_ERR("%s", e.what());
    return 1;
  }
#if HANDOFF_WITH_DDS
  if (file.transport.kind == "dds") {
    using handoff::dds_transport::DdsError;
    try {
      links->dds = std::make_unique<handoff::dds_transport::DdsLink>(
          file.transport.dds, handoff::dds_transport::DdsRole::kController, num_joints);
      // Nothing is published before the robot is found, is the configured variant and
      // has no other controller.
      links->dds->start_controller([](const std::string& line) { HLOG_INFO("dds: %s", line.c_str()); });
    } catch (const DdsError& e) {
      HLOG_ERR("DDS: %s", e.what());
      return e.kind() == DdsError::Kind::kRefused ? 2 : 1;
    }
    links->robot = std::make_unique<handoff::transport::DdsRobotLink>(
        *links->dds, *links->lcm, lockstep, std::llround(1e9 / controller.config().tracker_rate_hz));
  }
#endif
  if (!links->robot) links->robot = std::make_unique<handoff::transport::LcmRobotLink>(*links->lcm);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  handoff::logging::set_tag("runtime");
  Options options;
  if (!parse_args(argc, argv, &options)) {
    print_usage(stderr);
    return 2;
  }
  if (options.lcm_url) {
    if (const std::string problem = handoff::lcm_transport::lcm_url_problem(*options.lcm_url); !problem.empty()) {
      HLOG_ERR("configuration error: --lcm-url: %s, got '%s'", problem.c_str(), options.lcm_url->c_str());
      return 2;
    }
  }

  // SIGHUP's default action would kill us: handlers go in before anything slow.
  handoff::service::install_signal_handlers();
  Service service(options.config_path, options.robot_path, options.policy_path);
  handoff::RuntimeFile file;
  try {
    // The whole file, before anything is opened: one line naming the file and field.
    handoff::service::CheckedFile checked =
        handoff::service::read_runtime_file(options.config_path, options.robot_path, options.policy_path);
    service.start(checked);
    file = std::move(checked.file);
  } catch (const std::exception& e) {
    HLOG_ERR("configuration error: %s", e.what());
    return 2;
  }

  handoff::Controller controller;
  if (const int rc = configure(options, file, &controller); rc != 0) return rc;
  handoff::app::RunOptions run;
  run.lockstep = options.lockstep_flag || file.transport.lockstep;
  run.lockstep_command = options.lockstep_command;
  run.duration_s = options.duration_s;
  run.auto_start = options.auto_start;
  run.lcm_url = options.lcm_url.value_or(file.transport.url);
  run.realtime = file.realtime;
  Links links;
  if (const int rc = open_links(options, file, controller, run.lockstep, &links); rc != 0) return rc;

  HLOG_INFO("robot %s, policy %s, %s over %s", controller.robot().name.c_str(),
            controller.contract().name.c_str(), run.lockstep ? "lockstep" : "free-running",
            file.transport.kind.c_str());
  std::unique_ptr<handoff::service::LatencyRecorder> latency;
  if (!options.latency_out.empty()) latency = std::make_unique<handoff::service::LatencyRecorder>();
  const int rc = handoff::app::run_controller(controller, *links.lcm, *links.robot, run, service, latency.get());
  if (latency) {
    HLOG_NOTICE("%s", latency->finish(options.latency_out, file.transport.kind, run.lockstep,
                                      controller.config().tracker_rate_hz).c_str());
  }
  return rc;
}
