// libFuzzer: the robot YAML (RobotConfig::load).
#include <cstdint>
#include <filesystem>

#include "common/robot_config.hpp"
#include "fuzz_input_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = std::filesystem::temp_directory_path().string();
  const std::string path = handoff::fuzz::write_input(dir, "robot", data, size);
  handoff::fuzz::expect_clean("robot yaml", [&] {
    const handoff::RobotConfig robot = handoff::RobotConfig::load(path);
    (void)robot.default_pose();
    (void)robot.joint_names();
  });
  return 0;
}
