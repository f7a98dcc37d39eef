// The runtime YAML (config/runtime/*.yaml), read and validated in one pass: every section
// as its stage's own type. handoff-runtime, handoff-sim-bridge and the Python bindings
// all read the file through here, so a bad file gets the same error everywhere: a
// ConfigError naming the file and the dotted field; unknown keys are refused.
//
// Whether the files it names exist is not checked here: the runtime checks them (its
// --robot / --policy replace them), and other readers resolve them their own way.
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>

#include "common/log.hpp"
#include "controller/controller.hpp"
#include "loop/rate_loop.hpp"
#include "transport/dds/dds_config.hpp"
#include "transport/lcm/lcm_link.hpp"

namespace handoff {

struct TransportSettings {
  std::string kind = "lcm";                // the robot link: lcm | dds (LCM carries the rest either way)
  std::string url = lcm_transport::kDefaultLcmUrl;
  bool lockstep = false;
  dds_transport::DdsConfig dds;            // transport.dds; its defaults when absent
};

struct LogSettings {
  logging::Level level = logging::Level::kInfo;
  double status_interval_s = 10.0;         // the loop's status line; 0 = never
};

struct RuntimeFile {
  std::string path;                        // the file read
  std::string robot_path, policy_path;     // as written, resolved by resolve_data_path
  ControllerConfig controller;
  TransportSettings transport;
  lcm_transport::LcmTopics topics;
  RealtimeOptions realtime;                // the `loop:` section
  LogSettings log;

  // Reads and validates `path`; throws ConfigError.
  static RuntimeFile load(const std::string& path);
  // The same for a document already parsed from `path` (a reader that keeps the tree).
  static RuntimeFile parse(const YAML::Node& root, const std::string& path);
};

}  // namespace handoff
