#include "runtime_file/runtime_file.hpp"

#include "common/data_dir.hpp"
#include "common/yaml_fields.hpp"

namespace handoff {

namespace yf = yaml_fields;

namespace {

void require_map(const YAML::Node& node, const std::string& field, const std::string& file) {
  if (!node.IsMap()) yf::fail(file, field, "expected a mapping");
}

TransportSettings parse_transport(const YAML::Node& transport, const std::string& file) {
  TransportSettings t;
  require_map(transport, "transport", file);
  yf::reject_unknown(transport, {"kind", "url", "lockstep", "dds"}, "transport", file);
  if (transport["kind"]) t.kind = yf::as_string(transport["kind"], "transport.kind", file);
  if (t.kind != "lcm" && t.kind != "dds") yf::fail(file, "transport.kind", "must be 'lcm' or 'dds', got '" + t.kind + "'");
#if !HANDOFF_WITH_DDS
  if (t.kind == "dds") {
    yf::fail(file, "transport.kind", "this build has no DDS transport (install cyclonedds-dev and rebuild)");
  }
#endif
  if (transport["url"]) {
    t.url = yf::as_string(transport["url"], "transport.url", file);
    if (const std::string problem = lcm_transport::lcm_url_problem(t.url); !problem.empty()) {
      yf::fail(file, "transport.url", problem + ", got '" + t.url + "'");
    }
  }
  if (transport["lockstep"]) t.lockstep = yf::as_bool(transport["lockstep"], "transport.lockstep", file);
  if (const YAML::Node dds = transport["dds"]) t.dds = dds_transport::DdsConfig::parse(dds, file);
  return t;
}

RealtimeOptions parse_loop(const YAML::Node& loop, const std::string& file) {
  RealtimeOptions r;
  require_map(loop, "loop", file);
  yf::reject_unknown(loop, {"realtime_priority", "cpu"}, "loop", file);
  if (loop["realtime_priority"]) {
    r.priority = yf::as_int(loop["realtime_priority"], "loop.realtime_priority", file);
    if (r.priority < 0 || r.priority > 99) yf::fail(file, "loop.realtime_priority", "must be 0 (no SCHED_FIFO) .. 99");
  }
  if (loop["cpu"]) {
    r.cpu = yf::as_int(loop["cpu"], "loop.cpu", file);
    if (r.cpu < -1) yf::fail(file, "loop.cpu", "must be -1 (no pinning) or a CPU number");
  }
  return r;
}

LogSettings parse_log(const YAML::Node& log, const std::string& file) {
  LogSettings s;
  require_map(log, "log", file);
  yf::reject_unknown(log, {"level", "status_interval_s"}, "log", file);
  if (log["level"]) {
    const std::string text = yf::as_string(log["level"], "log.level", file);
    if (!logging::parse_level(text, &s.level)) {
      yf::fail(file, "log.level", "must be err, warning, notice, info or debug, got '" + text + "'");
    }
  }
  if (log["status_interval_s"]) {
    s.status_interval_s = yf::as_double(log["status_interval_s"], "log.status_interval_s", file);
    if (!(s.status_interval_s >= 0.0)) yf::fail(file, "log.status_interval_s", "must be >= 0 (0: never)");
  }
  return s;
}

}  // namespace

RuntimeFile RuntimeFile::load(const std::string& path) { return parse(yf::load_file(path), path); }

RuntimeFile RuntimeFile::parse(const YAML::Node& root, const std::string& file) {
  if (!root.IsMap()) yf::fail(file, "(top level)", "expected a mapping of sections");
  yf::reject_unknown(root, {"robot", "policy", "controller", "transport", "topics", "loop", "log"}, "", file);
  RuntimeFile out;
  out.path = file;
  out.robot_path = resolve_data_path(yf::get_string(root, "robot", "", file));
  out.policy_path = resolve_data_path(yf::get_string(root, "policy", "", file));
  out.controller = ControllerConfig::parse(yf::require(root, "controller", "", file), file);
  if (const YAML::Node transport = root["transport"]) out.transport = parse_transport(transport, file);
  if (const YAML::Node topics = root["topics"]) out.topics = lcm_transport::LcmTopics::parse(topics, file);
  if (const YAML::Node loop = root["loop"]) out.realtime = parse_loop(loop, file);
  if (const YAML::Node log = root["log"]) out.log = parse_log(log, file);
  return out;
}

}  // namespace handoff
