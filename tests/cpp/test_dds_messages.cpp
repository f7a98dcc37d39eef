// unitree_hg message layout, CRC and conversions (no network). The known CRC is the
// one tests/python/test_dds_interop.py computes independently (CRC-32/MPEG-2 over
// struct-packed bytes) for the same LowCmd.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "common/robot_config.hpp"
#include "test_support.hpp"
#include "transport/dds/dds_conversions.hpp"
#include "transport/dds/dds_link.hpp"
#include "transport/dds/unitree_crc.hpp"

namespace dt = handoff::dds_transport;

namespace {

constexpr int kJoints = 29;

handoff::JointCommand known_command() {
  handoff::JointCommand c;
  c.resize(kJoints);
  for (int i = 0; i < kJoints; ++i) {
    c.q[i] = 0.1 * i;
    c.dq[i] = -0.01 * i;
    c.tau_ff[i] = 0.5;
    c.kp[i] = 100.0 + i;
    c.kd[i] = 2.0;
  }
  return c;
}

}  // namespace

TEST(DdsMessages, PackedSizesMatchTheRobot) {
  EXPECT_EQ(sizeof(dt::LowCmd), 1004u);
  EXPECT_EQ(sizeof(dt::LowState), 2092u);
}

TEST(DdsMessages, LowCmdCrcOnAKnownVector) {
  dt::LowCmd msg;
  std::memset(&msg, 0, sizeof(msg));
  dt::to_lowcmd(known_command(), 0, 5, 1234, &msg);
  EXPECT_EQ(msg.crc, 0xE67292ADu);
  EXPECT_EQ(dt::lowcmd_crc(msg), msg.crc);
  // Word and byte entry points agree; the crc word itself is excluded.
  uint32_t words[sizeof(msg) / 4];
  std::memcpy(words, &msg, sizeof(msg));
  EXPECT_EQ(dt::crc32_words(words, sizeof(msg) / 4 - 1), msg.crc);
  msg.crc ^= 0xFFFFFFFFu;
  EXPECT_EQ(dt::lowcmd_crc(msg), 0xE67292ADu);
}

TEST(DdsMessages, UnusedSlotsAreZeroedAndDisabled) {
  dt::LowCmd msg;
  std::memset(&msg, 0, sizeof(msg));
  dt::to_lowcmd(known_command(), 0, 6, 0, &msg);
  msg.motor_cmd[30].kp = 5.0f;  // stale content in an unused slot is overwritten
  dt::to_lowcmd(known_command(), 0, 6, 0, &msg);
  EXPECT_EQ(msg.mode_machine, 6);
  for (int i = 0; i < kJoints; ++i) EXPECT_EQ(msg.motor_cmd[i].mode, 1);
  const auto* bytes = reinterpret_cast<const unsigned char*>(&msg.motor_cmd[kJoints]);
  for (size_t b = 0; b < (35 - kJoints) * sizeof(msg.motor_cmd[0]); ++b) ASSERT_EQ(bytes[b], 0) << b;
}

TEST(DdsMessages, LowStateRoundTripAndCrcRejection) {
  handoff::RobotState in;
  in.resize(kJoints);
  in.tick = 77;
  in.imu.quat_wxyz = {0.9, 0.1, 0.0, 0.0};
  in.imu.gyro = {0.1, 0.2, 0.3};
  for (int i = 0; i < kJoints; ++i) in.q[i] = 0.01 * i;
  dt::LowState msg;
  std::memset(&msg, 0, sizeof(msg));
  dt::to_lowstate(in, 5, &msg);
  handoff::RobotState out;
  out.resize(kJoints);
  ASSERT_EQ(dt::from_lowstate(msg, kJoints, &out), dt::DdsDecodeError::kNone);
  EXPECT_EQ(out.tick, 77);
  EXPECT_NEAR(out.q[28], 0.28, 1e-6);
  const double n = std::sqrt(0.82);
  EXPECT_NEAR(out.imu.quat_wxyz[0], 0.9 / n, 1e-6);  // normalized
  EXPECT_NEAR(out.imu.gyro[2], 0.3, 1e-6);

  // A flipped bit anywhere is a CRC failure and leaves the output untouched.
  msg.motor_state[3].q += 1.0f;
  out.q[3] = -42.0;
  EXPECT_EQ(dt::from_lowstate(msg, kJoints, &out), dt::DdsDecodeError::kCrc);
  EXPECT_EQ(out.q[3], -42.0);

  // Valid CRC over bad values: rejected too.
  msg.motor_state[3].q = std::numeric_limits<float>::quiet_NaN();
  msg.crc = dt::lowstate_crc(msg);
  EXPECT_EQ(dt::from_lowstate(msg, kJoints, &out), dt::DdsDecodeError::kNonFinite);
  msg.motor_state[3].q = 0.0f;
  for (float& q : msg.imu_state.quaternion) q = 0.0f;
  msg.crc = dt::lowstate_crc(msg);
  EXPECT_EQ(dt::from_lowstate(msg, kJoints, &out), dt::DdsDecodeError::kInvalidValue);
}

TEST(DdsMessages, LowCmdDecodeForTheSimDisablesMode0Slots) {
  dt::LowCmd msg;
  std::memset(&msg, 0, sizeof(msg));
  dt::to_lowcmd(known_command(), 0, 5, 9, &msg);
  msg.motor_cmd[4].mode = 0;
  msg.crc = dt::lowcmd_crc(msg);
  handoff::JointCommand out;
  out.resize(kJoints);
  uint32_t echo = 0;
  ASSERT_EQ(dt::from_lowcmd(msg, kJoints, &out, &echo), dt::DdsDecodeError::kNone);
  EXPECT_EQ(echo, 9u);
  EXPECT_EQ(out.kp[4], 0.0);
  EXPECT_EQ(out.kd[4], 0.0);
  EXPECT_FLOAT_EQ(out.kp[5], 105.0f);
  msg.motor_cmd[5].kp = -1.0f;
  msg.crc = dt::lowcmd_crc(msg);
  EXPECT_EQ(dt::from_lowcmd(msg, kJoints, &out, &echo), dt::DdsDecodeError::kInvalidValue);
  msg.crc ^= 1u;
  EXPECT_EQ(dt::from_lowcmd(msg, kJoints, &out, &echo), dt::DdsDecodeError::kCrc);
}

TEST(DdsMessages, WirelessRemoteButtons) {
  dt::LowState msg;
  std::memset(&msg, 0, sizeof(msg));
  msg.wireless_remote[2] = 0x03;  // R1 | L1
  msg.wireless_remote[3] = 0x01;  // A
  const uint16_t buttons = dt::remote_buttons(msg);
  EXPECT_TRUE(buttons & (1u << dt::remote_button_index("R1")));
  EXPECT_TRUE(buttons & (1u << dt::remote_button_index("L1")));
  EXPECT_TRUE(buttons & (1u << dt::remote_button_index("A")));
  EXPECT_FALSE(buttons & (1u << dt::remote_button_index("B")));
  EXPECT_EQ(dt::remote_button_index("nope"), -1);
}

TEST(DdsConfig, LoadsTheSimConfigAndValidates) {
  const auto config = handoff::RuntimeFile::load(handoff::test::source_path("config/runtime/sim_dds.yaml")).transport.dds;
  EXPECT_EQ(config.domain, 0);
  EXPECT_EQ(config.interface, "lo");
  EXPECT_FALSE(config.allow_multicast);
  EXPECT_EQ(config.mode_machine, 5);
  const std::string xml = config.cyclone_config();
  EXPECT_NE(xml.find("<NetworkInterface name=\"lo\"/>"), std::string::npos);
  EXPECT_NE(xml.find("<AllowMulticast>false</AllowMulticast>"), std::string::npos);
  EXPECT_NE(xml.find("<Peer address=\"127.0.0.1\"/>"), std::string::npos);

  handoff::test::TempDir dir;
  const std::string text = handoff::test::read_text(handoff::test::source_path("config/runtime/sim_dds.yaml"));
  const std::string no_variant = dir.write("a.yaml", handoff::test::replace_once(text, "mode_machine: 5", ""));
  EXPECT_THROW(handoff::RuntimeFile::load(no_variant), handoff::ConfigError);
  const std::string no_peers = dir.write("b.yaml", handoff::test::replace_once(text, "peers: \\[\"127.0.0.1\"\\]",
                                                                               "peers: []"));
  EXPECT_THROW(handoff::RuntimeFile::load(no_peers), handoff::ConfigError);
}
