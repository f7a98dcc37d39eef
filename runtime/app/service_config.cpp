#include "service_config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <utility>

#include "common/data_dir.hpp"
#include "common/yaml_fields.hpp"

namespace handoff::service {

namespace yf = handoff::yaml_fields;

const std::vector<std::string> kReloadableKeys = {"controller.command_timeout_s", "controller.command_decay_s",
                                                  "log.level", "log.status_interval_s"};

namespace {

// `value` names a file: a command-line path (relative to the working directory) or, with
// `in_config`, a path inside the runtime YAML (relative to handoff::data_path_base()).
void require_file(const std::string& value, const std::string& field, const std::string& file, bool in_config) {
  std::error_code ec;
  if (value.empty()) yf::fail(file, field, "empty path");
  const std::string path = in_config ? handoff::resolve_data_path(value) : value;
  if (!std::filesystem::is_regular_file(path, ec)) {
    yf::fail(file, field, "file not found: '" + path + "' (relative paths are relative to " +
                              (in_config ? handoff::data_path_base() : std::string("the working directory")) + ")");
  }
}

void flatten(const YAML::Node& node, const std::string& prefix, FlatConfig* out) {
  if (node.IsMap()) {
    for (const auto& item : node) flatten(item.second, yf::join(prefix, item.first.Scalar()), out);
  } else if (node.IsSequence()) {
    std::string text = "[";
    for (size_t i = 0; i < node.size(); ++i) {
      text += (i ? ", " : "") + (node[i].IsScalar() ? node[i].Scalar() : YAML::Dump(node[i]));
    }
    (*out)[prefix] = text + "]";
  } else if (node.IsScalar()) {
    (*out)[prefix] = node.Scalar();
  } else {
    (*out)[prefix] = "~";
  }
}

}  // namespace

CheckedFile read_runtime_file(const std::string& path, const std::optional<std::string>& robot_override,
                              const std::optional<std::string>& policy_override) {
  const YAML::Node root = yf::load_file(path);
  CheckedFile checked{RuntimeFile::parse(root, path), {}};
  const RuntimeFile& file = checked.file;
  if (robot_override) require_file(*robot_override, "--robot", path, false);
  else require_file(file.robot_path, "robot", path, true);
  if (policy_override) require_file(*policy_override, "--policy", path, false);
  else require_file(file.policy_path, "policy", path, true);
  if (!file.transport.dds.config_file.empty()) {
    require_file(file.transport.dds.config_file, "transport.dds.config_file", path, true);
  }
  flatten(root, "", &checked.flat);
  return checked;
}

ReloadableSettings reloadable_settings(const RuntimeFile& file) {
  ReloadableSettings s;
  s.command_timeout_s = file.controller.command_timeout_s;
  s.command_decay_s = file.controller.command_decay_s;
  s.log_level = file.log.level;
  s.status_interval_s = file.log.status_interval_s;
  return s;
}

bool is_reloadable(const std::string& key) {
  return std::find(kReloadableKeys.begin(), kReloadableKeys.end(), key) != kReloadableKeys.end();
}

ReloadPlan plan_reload(const std::string& file, const FlatConfig& running,
                       const std::optional<std::string>& robot_override,
                       const std::optional<std::string>& policy_override) {
  ReloadPlan plan;
  try {
    CheckedFile checked = read_runtime_file(file, robot_override, policy_override);
    plan.settings = reloadable_settings(checked.file);
    plan.flat = std::move(checked.flat);
  } catch (const std::exception& e) {
    plan.error = e.what();
    return plan;
  }
  std::set<std::string> keys;
  for (const auto& [k, v] : running) keys.insert(k);
  for (const auto& [k, v] : plan.flat) keys.insert(k);
  for (const std::string& key : keys) {
    const auto a = running.find(key);
    const auto b = std::as_const(plan.flat).find(key);
    const std::string old_value = a == running.end() ? "(unset)" : a->second;
    const std::string new_value = b == plan.flat.end() ? "(unset)" : b->second;
    if (old_value == new_value) continue;
    const std::string line = "key=" + key + " old=" + logging::quoted(old_value) + " new=" + logging::quoted(new_value);
    (is_reloadable(key) ? plan.applied : plan.ignored).push_back(line);
  }
  plan.ok = true;
  return plan;
}

Reloader::~Reloader() {
  if (thread_.joinable()) thread_.join();
}

void Reloader::start(std::string path, FlatConfig running, std::optional<std::string> robot_override,
                     std::optional<std::string> policy_override) {
  if (thread_.joinable()) return;
  done_.store(false);
  thread_ = std::thread([this, path = std::move(path), running = std::move(running),
                         robot_override = std::move(robot_override), policy_override = std::move(policy_override)] {
    plan_ = plan_reload(path, running, robot_override, policy_override);
    done_.store(true, std::memory_order_release);
  });
}

ReloadPlan Reloader::take() {
  if (thread_.joinable()) thread_.join();
  done_.store(false);
  return std::move(plan_);
}

}  // namespace handoff::service
