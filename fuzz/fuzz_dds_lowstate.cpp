// libFuzzer target: the robot-link decoders over unitree_hg bytes (dds_conversions):
// from_lowstate (controller side, with the health fields the fault monitor reads and
// the wireless remote) and from_lowcmd (the sim bridge's side). The first byte: bit 0
// selects LowState/LowCmd, bit 1 "fix up the CRC" so the decoding after the CRC check
// is reached (random bytes almost never carry a valid CRC). The rest fills the packed
// message (zero-padded / truncated to its size).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "transport/dds/dds_conversions.hpp"

namespace dt = handoff::dds_transport;

namespace {
constexpr int kJoints = 29;
void check(bool ok) {
  if (!ok) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const bool lowcmd = data[0] & 1;
  const bool fix_crc = data[0] & 2;
  const uint8_t* payload = data + 1;
  const size_t n = size - 1;
  if (!lowcmd) {
    dt::LowState msg;
    std::memset(&msg, 0, sizeof(msg));
    std::memcpy(&msg, payload, n < sizeof(msg) ? n : sizeof(msg));
    if (fix_crc) msg.crc = dt::lowstate_crc(msg);
    handoff::RobotState state;
    state.resize(kJoints);
    state.health.resize_motors(kJoints);
    if (dt::from_lowstate(msg, kJoints, &state) == dt::DdsDecodeError::kNone) {
      for (int i = 0; i < kJoints; ++i) {
        check(std::isfinite(state.q[i]) && std::isfinite(state.dq[i]) && std::isfinite(state.tau[i]));
      }
      double norm = 0.0;
      for (double v : state.imu.quat_wxyz) {
        check(std::isfinite(v));
        norm += v * v;
      }
      check(std::abs(norm - 1.0) < 1e-6);
      check(state.health.remote_buttons == dt::remote_buttons(msg));
    } else {
      check(!fix_crc || msg.crc == dt::lowstate_crc(msg));
    }
  } else {
    dt::LowCmd msg;
    std::memset(&msg, 0, sizeof(msg));
    std::memcpy(&msg, payload, n < sizeof(msg) ? n : sizeof(msg));
    if (fix_crc) msg.crc = dt::lowcmd_crc(msg);
    handoff::JointCommand command;
    command.resize(kJoints);
    uint32_t echo = 0;
    if (dt::from_lowcmd(msg, kJoints, &command, &echo) == dt::DdsDecodeError::kNone) {
      for (int i = 0; i < kJoints; ++i) {
        check(std::isfinite(command.q[i]) && command.kp[i] >= 0.0 && command.kd[i] >= 0.0);
      }
    }
  }
  return 0;
}
