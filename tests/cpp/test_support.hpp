// Shared helpers for the runtime tests: repo paths, temp files, standing states and
// a tiny ONNX writer (hand-encoded protobuf) for metadata tests.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include "bench/allocation_counter.hpp"
#include "contract/policy_contract.hpp"
#include "common/robot_config.hpp"
#include "controller/controller.hpp"
#include "policy/policy_runner.hpp"
#include "runtime_file/runtime_file.hpp"

namespace handoff::test {

inline std::string source_path(const std::string& relative) { return std::string(HANDOFF_SOURCE_DIR) + "/" + relative; }
inline std::string robot_yaml() { return source_path("config/robots/g1_29dof.yaml"); }
inline std::string holosoma_yaml() { return source_path("config/policies/holosoma_g1_walk.yaml"); }
inline std::string template_yaml() { return source_path("config/policies/handoff_student.template.yaml"); }

inline std::string read_text(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A fresh directory per test, removed at destruction.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("handoff_test_" + std::string(info->test_suite_name()) + "_" + info->name() + "_" +
             std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string write(const std::string& name, const std::string& text) const {
    const std::string file = (path_ / name).string();
    std::ofstream(file) << text;
    return file;
  }
  std::string path(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

// Replaces the first match of `pattern` in `text` (fails the test if absent).
inline std::string replace_once(const std::string& text, const std::string& pattern, const std::string& with) {
  std::smatch match;
  const std::regex re(pattern);
  EXPECT_TRUE(std::regex_search(text, match, re)) << "pattern not found: " << pattern;
  return std::regex_replace(text, re, with, std::regex_constants::format_first_only);
}

// What one warm, bare PolicyRunner::run of `contract` allocates: ONNX Runtime's own per-call
// bookkeeping, the ceiling for a controller policy tick.
inline long ort_run_allocations(const PolicyContract& contract) {
  PolicyRunner bare;
  bare.load(contract);
  for (int i = 0; i < 3; ++i) bare.run();
  bench::AllocationCount scope;
  bare.run();
  return scope.count();
}

inline void ensure_site_packages() { ::setenv("HANDOFF_SITE_PACKAGES", HANDOFF_SITE_PACKAGES, 0); }

inline RobotState standing_state(const RobotConfig& robot, int64_t time_ns = 0) {
  RobotState state;
  state.resize(robot.num_joints());
  state.q = robot.default_pose();
  state.time_ns = time_ns;
  return state;
}

// --- a minimal ONNX model writer (protobuf wire format), enough for Identity graphs.
namespace onnx_writer {
inline void varint(std::string& out, uint64_t value) {
  while (value >= 0x80) {
    out.push_back(static_cast<char>((value & 0x7f) | 0x80));
    value >>= 7;
  }
  out.push_back(static_cast<char>(value));
}
inline void field_varint(std::string& out, int field, uint64_t value) {
  varint(out, static_cast<uint64_t>(field) << 3);
  varint(out, value);
}
inline void field_bytes(std::string& out, int field, const std::string& bytes) {
  varint(out, (static_cast<uint64_t>(field) << 3) | 2);
  varint(out, bytes.size());
  out += bytes;
}
inline std::string value_info(const std::string& name, int64_t dim) {
  std::string shape, d1, d2;
  field_varint(d1, 1, 1);
  field_varint(d2, 1, static_cast<uint64_t>(dim));
  field_bytes(shape, 1, d1);
  field_bytes(shape, 1, d2);
  std::string tensor;
  field_varint(tensor, 1, 1);  // FLOAT
  field_bytes(tensor, 2, shape);
  std::string type;
  field_bytes(type, 1, tensor);
  std::string info;
  field_bytes(info, 1, name);
  field_bytes(info, 2, type);
  return info;
}
// y = Identity(x), x/y float[1, dim]; optional metadata entry.
inline std::string identity_model(const std::string& in, const std::string& out, int64_t dim,
                                  const std::string& meta_key = "", const std::string& meta_value = "") {
  std::string node;
  field_bytes(node, 1, in);
  field_bytes(node, 2, out);
  field_bytes(node, 4, "Identity");
  std::string graph;
  field_bytes(graph, 1, node);
  field_bytes(graph, 2, "g");
  field_bytes(graph, 11, value_info(in, dim));
  field_bytes(graph, 12, value_info(out, dim));
  std::string opset;
  field_bytes(opset, 1, "");
  field_varint(opset, 2, 13);
  std::string model;
  field_varint(model, 1, 8);  // ir_version
  field_bytes(model, 8, opset);
  field_bytes(model, 7, graph);
  if (!meta_key.empty()) {
    std::string entry;
    field_bytes(entry, 1, meta_key);
    field_bytes(entry, 2, meta_value);
    field_bytes(model, 14, entry);
  }
  return model;
}
}  // namespace onnx_writer

inline std::string write_binary(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

}  // namespace handoff::test
