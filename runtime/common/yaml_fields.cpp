#include "common/yaml_fields.hpp"

#include <cmath>
#include <fstream>

namespace handoff::yaml_fields {

void fail(const std::string& file, const std::string& field, const std::string& what) {
  throw ConfigError(file + ": field '" + field + "': " + what);
}

YAML::Node load_file(const std::string& path) {
  std::ifstream probe(path);
  if (!probe) throw ConfigError(path + ": cannot open file");
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw ConfigError(path + ": YAML error: " + e.what());
  }
}

YAML::Node require(const YAML::Node& parent, const std::string& key, const std::string& path,
                   const std::string& file) {
  if (!parent.IsMap()) fail(file, path.empty() ? "<root>" : path, "expected a mapping");
  YAML::Node child = parent[key];
  if (!child.IsDefined() || child.IsNull()) fail(file, join(path, key), "missing");
  return child;
}

double as_double(const YAML::Node& node, const std::string& path, const std::string& file) {
  if (!node.IsScalar()) fail(file, path, "expected a number");
  double value = 0.0;
  if (!YAML::convert<double>::decode(node, value)) fail(file, path, "expected a number, got '" + node.Scalar() + "'");
  if (!std::isfinite(value)) fail(file, path, "must be finite");
  return value;
}

int as_int(const YAML::Node& node, const std::string& path, const std::string& file) {
  if (!node.IsScalar()) fail(file, path, "expected an integer");
  int value = 0;
  if (!YAML::convert<int>::decode(node, value)) fail(file, path, "expected an integer, got '" + node.Scalar() + "'");
  return value;
}

bool as_bool(const YAML::Node& node, const std::string& path, const std::string& file) {
  if (!node.IsScalar()) fail(file, path, "expected true/false");
  bool value = false;
  if (!YAML::convert<bool>::decode(node, value)) fail(file, path, "expected true/false, got '" + node.Scalar() + "'");
  return value;
}

std::string as_string(const YAML::Node& node, const std::string& path, const std::string& file) {
  if (!node.IsScalar()) fail(file, path, "expected a string");
  return node.Scalar();
}

std::vector<double> as_doubles(const YAML::Node& node, const std::string& path, const std::string& file) {
  if (!node.IsSequence()) fail(file, path, "expected a list of numbers");
  std::vector<double> out;
  out.reserve(node.size());
  for (size_t i = 0; i < node.size(); ++i) out.push_back(as_double(node[i], index(path, i), file));
  return out;
}

std::vector<std::string> as_strings(const YAML::Node& node, const std::string& path, const std::string& file) {
  if (!node.IsSequence()) fail(file, path, "expected a list of strings");
  std::vector<std::string> out;
  out.reserve(node.size());
  for (size_t i = 0; i < node.size(); ++i) out.push_back(as_string(node[i], index(path, i), file));
  return out;
}

std::vector<int64_t> as_int64s(const YAML::Node& node, const std::string& path, const std::string& file) {
  if (!node.IsSequence()) fail(file, path, "expected a list of integers");
  std::vector<int64_t> out;
  for (size_t i = 0; i < node.size(); ++i) {
    int64_t value = 0;
    if (!node[i].IsScalar() || !YAML::convert<int64_t>::decode(node[i], value)) {
      fail(file, index(path, i), "expected an integer");
    }
    out.push_back(value);
  }
  return out;
}

}  // namespace handoff::yaml_fields
