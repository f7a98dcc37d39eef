// The loaders read files (and resolve relative paths against them), so each input is
// written to a fixed per-process file first. ConfigError (ContractError is one) is the
// loaders' documented answer to a bad file; anything else escaping is a finding.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <system_error>
#include <typeinfo>
#include <vector>

#include "common/robot_config.hpp"  // ConfigError

namespace handoff::fuzz {

// What this process wrote to the temp dir, removed when it exits (a crash leaves it).
struct Scratch {
  std::vector<std::filesystem::path> paths;
  ~Scratch() {
    std::error_code ignored;
    for (const auto& p : paths) std::filesystem::remove_all(p, ignored);
  }
};
inline Scratch& scratch() {
  static Scratch s;
  return s;
}

// `dir` decides what relative paths inside the input resolve against.
inline std::string write_input(const std::string& dir, const char* stem, const uint8_t* data, size_t size) {
  const std::string path = dir + "/." + stem + "_fuzz_" + std::to_string(::getpid()) + ".yaml";
  std::vector<std::filesystem::path>& written = scratch().paths;
  if (std::find(written.begin(), written.end(), path) == written.end()) written.push_back(path);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) {
    std::perror(path.c_str());
    std::abort();
  }
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

// A fresh folder in the temp dir with a link to each file of `source`, so relative
// references from an input written there resolve as from `source` itself.
inline std::string linked_folder(const std::string& source) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("handoff_fuzz_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  scratch().paths.push_back(dir);
  for (const fs::directory_entry& entry : fs::directory_iterator(source)) {
    fs::create_symlink(entry.path(), dir / entry.path().filename());
  }
  return dir.string();
}

// Runs `load`; a ConfigError is a refusal (fine), any other exception is reported and aborts.
template <typename Load>
void expect_clean(const char* what, Load&& load) {
  try {
    load();
  } catch (const ConfigError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: escaped as %s, not ConfigError: %s\n", what, typeid(e).name(), e.what());
    std::abort();
  }
}

}  // namespace handoff::fuzz
