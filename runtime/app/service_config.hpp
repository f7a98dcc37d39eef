// The runtime YAML as a whole: validated at start (unknown keys, wrong types, missing
// files -> one ConfigError naming the file and the field), flattened to dotted keys
// for the SIGHUP diff, and the few settings a reload may change.
//
// Reloadable (applied between ticks, each change logged old -> new):
//   controller.command_timeout_s, controller.command_decay_s   planner command staleness
//   log.level                                                  err|warning|notice|info|debug
//   log.status_interval_s                                      period of the loop status line
// Everything else (robot, policy, controller.safety and every other controller key,
// transport, topics, loop) needs a restart: a reload that changes it logs a warning
// naming the key and keeps the running value. A file that no longer validates is
// rejected whole and the running settings stay.
#pragma once

#include <atomic>
#include <map>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "common/log.hpp"
#include "runtime_file/runtime_file.hpp"

namespace handoff::service {

extern const std::vector<std::string> kReloadableKeys;

struct ReloadableSettings {
  double command_timeout_s = 0.5;
  double command_decay_s = 0.5;
  logging::Level log_level = logging::Level::kInfo;
  double status_interval_s = 10.0;
};

using FlatConfig = std::map<std::string, std::string>;  // "controller.safety.max_tilt_rad" -> "1.0"

// The runtime file as this binary starts from it: typed, and flattened for the SIGHUP diff.
struct CheckedFile {
  RuntimeFile file;
  FlatConfig flat;
};

// Reads `path` once (RuntimeFile::parse) and checks that the files it names exist.
// `robot_override` / `policy_override`: the --robot / --policy paths, checked instead of
// the file's. Throws ConfigError.
CheckedFile read_runtime_file(const std::string& path, const std::optional<std::string>& robot_override = std::nullopt,
                              const std::optional<std::string>& policy_override = std::nullopt);

ReloadableSettings reloadable_settings(const RuntimeFile& file);

bool is_reloadable(const std::string& key);

struct ReloadPlan {
  bool ok = false;
  std::string error;                       // when !ok
  ReloadableSettings settings;             // the new values (when ok)
  FlatConfig flat;                         // the new file (when ok)
  std::vector<std::string> applied;        // "key old -> new"
  std::vector<std::string> ignored;        // changed but not reloadable
};

// Parses and validates `path` and diffs it against `running`.
ReloadPlan plan_reload(const std::string& path, const FlatConfig& running,
                       const std::optional<std::string>& robot_override,
                       const std::optional<std::string>& policy_override);

// Runs plan_reload on a helper thread so the control loop never parses YAML.
class Reloader {
 public:
  ~Reloader();
  bool busy() const { return thread_.joinable(); }
  void start(std::string path, FlatConfig running, std::optional<std::string> robot_override,
             std::optional<std::string> policy_override);
  bool ready() const { return done_.load(std::memory_order_acquire); }
  ReloadPlan take();  // when ready()

 private:
  std::thread thread_;
  std::atomic<bool> done_{false};
  ReloadPlan plan_;
};

}  // namespace handoff::service
