// The DDS link's settings (the runtime YAML's transport.dds). Plain data without Cyclone,
// so every build validates the section the same way, with or without the DDS transport.
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

namespace handoff::dds_transport {

struct DdsConfig {
  int domain = 0;
  std::string interface = "lo";          // NIC on the robot's network (e.g. enp2s0 on the G1's PC)
  bool allow_multicast = false;
  std::vector<std::string> peers{"127.0.0.1"};  // unicast discovery peers
  std::string config_file;                // a Cyclone XML file used instead of the three above
  std::string lowcmd_topic = "rt/lowcmd", lowstate_topic = "rt/lowstate";
  int mode_pr = 0;                        // 0 = pitch/roll (serial) ankle and waist
  int mode_machine = -1;                  // the robot variant this config is for (required)
  double discovery_timeout_s = 5.0;       // first LowState / reader match
  double exclusive_check_s = 0.5;         // extra time to discover another rt/lowcmd writer
  int crc_failure_limit = 5;              // LowState CRC failures in a row -> the controller damps

  // The `transport.dds` mapping of the runtime YAML `file` (throws ConfigError naming the field).
  static DdsConfig parse(const YAML::Node& section, const std::string& file);
  // The Cyclone configuration (XML fragment or file URI) for dds_create_domain.
  std::string cyclone_config() const;
  std::string describe() const;  // "domain 0, interface lo, multicast off, peers 127.0.0.1"
};

}  // namespace handoff::dds_transport
