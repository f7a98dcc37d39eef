// libFuzzer: the runtime YAML through the runtime's own reader (the typed loader of every
// section, the files it names, the reloadable settings, the flattening a reload diffs).
// Its paths are relative to the current directory: run from the repo root so the seeds'
// robot and policy files exist.
#include <cstdint>
#include <filesystem>

#include "app/service_config.hpp"
#include "fuzz_input_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = std::filesystem::temp_directory_path().string();
  const std::string path = handoff::fuzz::write_input(dir, "runtime", data, size);
  handoff::fuzz::expect_clean("runtime yaml", [&] {
    const handoff::service::CheckedFile checked = handoff::service::read_runtime_file(path);
    (void)handoff::service::reloadable_settings(checked.file);
  });
  return 0;
}
