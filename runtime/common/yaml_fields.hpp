// Field readers for the YAML loaders: every failure becomes a ConfigError naming
// the file and the dotted field path, so a bad config is fixed in one look.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <string>
#include <vector>

#include "common/robot_config.hpp"

namespace handoff::yaml_fields {

[[noreturn]] void fail(const std::string& file, const std::string& field, const std::string& what);

// Parses a whole file; a missing file or a syntax error names the file.
YAML::Node load_file(const std::string& path);

// The child `key` of `parent`; throws if missing or null.
YAML::Node require(const YAML::Node& parent, const std::string& key, const std::string& path,
                   const std::string& file);
inline std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}
inline std::string index(const std::string& path, size_t i) { return path + "[" + std::to_string(i) + "]"; }

double as_double(const YAML::Node& node, const std::string& path, const std::string& file);
int as_int(const YAML::Node& node, const std::string& path, const std::string& file);
bool as_bool(const YAML::Node& node, const std::string& path, const std::string& file);
std::string as_string(const YAML::Node& node, const std::string& path, const std::string& file);
std::vector<double> as_doubles(const YAML::Node& node, const std::string& path, const std::string& file);
std::vector<std::string> as_strings(const YAML::Node& node, const std::string& path, const std::string& file);
std::vector<int64_t> as_int64s(const YAML::Node& node, const std::string& path, const std::string& file);
// A sequence of exactly N numbers.
template <size_t N>
std::array<double, N> as_array(const YAML::Node& node, const std::string& path, const std::string& file) {
  std::vector<double> values = as_doubles(node, path, file);
  if (values.size() != N) {
    fail(file, path, "expected " + std::to_string(N) + " numbers, got " + std::to_string(values.size()));
  }
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) out[i] = values[i];
  return out;
}

// Shorthands: require(parent, key) then convert.
inline double get_double(const YAML::Node& p, const std::string& key, const std::string& path, const std::string& file) {
  return as_double(require(p, key, path, file), join(path, key), file);
}
inline int get_int(const YAML::Node& p, const std::string& key, const std::string& path, const std::string& file) {
  return as_int(require(p, key, path, file), join(path, key), file);
}
inline bool get_bool(const YAML::Node& p, const std::string& key, const std::string& path, const std::string& file) {
  return as_bool(require(p, key, path, file), join(path, key), file);
}
inline std::string get_string(const YAML::Node& p, const std::string& key, const std::string& path,
                              const std::string& file) {
  return as_string(require(p, key, path, file), join(path, key), file);
}

}  // namespace handoff::yaml_fields
