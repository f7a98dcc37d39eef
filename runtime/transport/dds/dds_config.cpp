#include "transport/dds/dds_config.hpp"

#include <sstream>

#include "common/data_dir.hpp"
#include "common/yaml_fields.hpp"

namespace handoff::dds_transport {

DdsConfig DdsConfig::parse(const YAML::Node& dds, const std::string& path) {
  namespace yf = handoff::yaml_fields;
  DdsConfig c;
  const std::string base = "transport.dds";
  if (!dds.IsMap()) yf::fail(path, base, "expected a mapping");
  yf::reject_unknown(dds,
                     {"domain", "interface", "allow_multicast", "peers", "config_file", "lowcmd_topic",
                      "lowstate_topic", "mode_pr", "mode_machine", "discovery_timeout_s", "exclusive_check_s",
                      "crc_failure_limit"},
                     base, path);
  auto field = [&](const char* key) { return yf::join(base, key); };
  if (dds["domain"]) c.domain = yf::as_int(dds["domain"], field("domain"), path);
  if (c.domain < 0 || c.domain > 230) yf::fail(path, field("domain"), "must be a DDS domain id in 0..230");
  if (dds["interface"]) c.interface = yf::as_string(dds["interface"], field("interface"), path);
  if (dds["allow_multicast"]) c.allow_multicast = yf::as_bool(dds["allow_multicast"], field("allow_multicast"), path);
  if (dds["peers"]) c.peers = yf::as_strings(dds["peers"], field("peers"), path);
  if (dds["config_file"]) {
    c.config_file = yf::as_string(dds["config_file"], field("config_file"), path);
    if (c.config_file.empty()) yf::fail(path, field("config_file"), "empty path");
    if (c.config_file.rfind("file://", 0) != 0) c.config_file = handoff::resolve_data_path(c.config_file);
  }
  if (dds["lowcmd_topic"]) c.lowcmd_topic = yf::as_string(dds["lowcmd_topic"], field("lowcmd_topic"), path);
  if (dds["lowstate_topic"]) c.lowstate_topic = yf::as_string(dds["lowstate_topic"], field("lowstate_topic"), path);
  if (dds["mode_pr"]) c.mode_pr = yf::as_int(dds["mode_pr"], field("mode_pr"), path);
  if (c.mode_pr != 0 && c.mode_pr != 1) yf::fail(path, field("mode_pr"), "must be 0 (pitch/roll) or 1 (A/B)");
  if (dds["mode_machine"]) c.mode_machine = yf::as_int(dds["mode_machine"], field("mode_machine"), path);
  if (c.mode_machine < 0 || c.mode_machine > 255) {
    yf::fail(path, field("mode_machine"),
             "is required: the robot variant's mode_machine (0..255) as its LowState reports it");
  }
  if (dds["discovery_timeout_s"]) {
    c.discovery_timeout_s = yf::as_double(dds["discovery_timeout_s"], field("discovery_timeout_s"), path);
  }
  if (!(c.discovery_timeout_s > 0.0)) yf::fail(path, field("discovery_timeout_s"), "must be > 0");
  if (dds["exclusive_check_s"]) {
    c.exclusive_check_s = yf::as_double(dds["exclusive_check_s"], field("exclusive_check_s"), path);
  }
  if (!(c.exclusive_check_s >= 0.0)) yf::fail(path, field("exclusive_check_s"), "must be >= 0");
  if (dds["crc_failure_limit"]) {
    c.crc_failure_limit = yf::as_int(dds["crc_failure_limit"], field("crc_failure_limit"), path);
  }
  if (c.crc_failure_limit < 1) yf::fail(path, field("crc_failure_limit"), "must be >= 1");
  if (!c.allow_multicast && c.peers.empty() && c.config_file.empty()) {
    // Cyclone would start and then never discover anyone: say so now.
    yf::fail(path, field("peers"), "without multicast, discovery needs at least one peer address");
  }
  return c;
}

std::string DdsConfig::cyclone_config() const {
  if (!config_file.empty()) {
    return config_file.rfind("file://", 0) == 0 ? config_file : "file://" + config_file;
  }
  std::ostringstream xml;
  xml << "<CycloneDDS><Domain id=\"any\"><General><Interfaces><NetworkInterface name=\"" << interface
      << "\"/></Interfaces><AllowMulticast>" << (allow_multicast ? "true" : "false")
      << "</AllowMulticast></General><Discovery>";
  // Unicast-only discovery finds peers by probing participant-index ports.
  if (!allow_multicast) xml << "<ParticipantIndex>auto</ParticipantIndex>";
  if (!peers.empty()) {
    xml << "<Peers>";
    for (const auto& peer : peers) xml << "<Peer address=\"" << peer << "\"/>";
    xml << "</Peers>";
  }
  xml << "</Discovery></Domain></CycloneDDS>";
  return xml.str();
}

std::string DdsConfig::describe() const {
  std::ostringstream out;
  out << "DDS domain " << domain;
  if (!config_file.empty()) {
    out << ", config " << config_file;
  } else {
    out << ", interface " << interface << ", multicast " << (allow_multicast ? "on" : "off");
    if (!peers.empty()) {
      out << ", peers";
      for (const auto& p : peers) out << " " << p;
    }
  }
  return out.str();
}

}  // namespace handoff::dds_transport
