// One LCM endpoint for either side of the robot link. The controller side
// (handoff-runtime) receives planner commands, operator requests and robot states and
// publishes joint commands, telemetry and safety events; the robot side (the sim
// bridge) receives joint commands and operator requests and publishes robot states.
//
// Messages are subscribed raw and decoded here so a malformed or mismatched message
// is counted and logged, never thrown into LCM's dispatch. Handlers are set once
// before handling starts; decoding and publishing reuse preallocated buffers.
#pragma once

#include <lcm/lcm-cpp.hpp>
#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "transport/lcm/lcm_conversions.hpp"

namespace handoff::lcm_transport {

class TransportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct LcmTopics {
  std::string command = "HANDOFF_COMMAND";
  std::string robot_state = "HANDOFF_ROBOT_STATE";
  std::string joint_command = "HANDOFF_JOINT_COMMAND";
  std::string telemetry = "HANDOFF_TELEMETRY";
  std::string operator_request = "HANDOFF_OPERATOR";
  std::string safety_event = "HANDOFF_SAFETY_EVENT";

  // The `topics:` mapping of the runtime YAML `file`; absent keys keep the defaults above.
  static LcmTopics parse(const YAML::Node& section, const std::string& file);  // throws ConfigError
};

// The LCM URL when the runtime YAML gives none: the local multicast group, on this host only.
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

// "" when `url` is a well-formed LCM URL (udpm://239.x.y.z:port?ttl=N, memq://, file://,
// tcpq://, mpudpm://), else what is wrong with it. Whether it can be opened (a multicast
// route) is the link's constructor's to find out.
std::string lcm_url_problem(const std::string& url);

enum class LinkRole { kController, kRobot };

struct LinkStats {
  int64_t robot_states = 0, joint_commands = 0, commands = 0, operator_requests = 0;  // accepted
  int64_t malformed = 0, size_mismatch = 0, non_finite = 0, invalid_value = 0;        // dropped
  int64_t publish_failures = 0;
  int64_t dropped() const { return malformed + size_mismatch + non_finite + invalid_value; }
};

struct OperatorMessage {
  int64_t time_ns = 0;
  int64_t seq = 0;
  int64_t source = 0;
  std::string request;
  std::array<double, 6> args{};
};

class LcmLink {
 public:
  // `state` is the decoded message; `raw` gives the sim-only extras (ground truth).
  using RobotStateHandler = std::function<void(const RobotState& state, const handoff_lcm::robot_state_t& raw)>;
  using JointCommandHandler = std::function<void(const JointCommand& command)>;
  struct CommandMeta {
    int64_t time_ns = 0, seq = 0, source = 0;
  };
  using CommandHandler = std::function<void(const CommandVector& command, const CommandMeta& meta)>;
  using OperatorHandler = std::function<void(const OperatorMessage& message)>;

  // Throws TransportError when the URL cannot be opened (e.g. udpm without a route).
  LcmLink(const std::string& url, const LcmTopics& topics, LinkRole role, int num_joints);
  ~LcmLink();
  LcmLink(const LcmLink&) = delete;
  LcmLink& operator=(const LcmLink&) = delete;

  void on_robot_state(RobotStateHandler handler) { robot_state_handler_ = std::move(handler); }
  void on_joint_command(JointCommandHandler handler) { joint_command_handler_ = std::move(handler); }
  void on_command(CommandHandler handler) { command_handler_ = std::move(handler); }
  void on_operator(OperatorHandler handler) { operator_handler_ = std::move(handler); }

  // Waits up to timeout_ms for one message and dispatches it: >0 handled, 0 timeout,
  // <0 LCM error. handle_pending() dispatches everything already queued.
  int handle(int timeout_ms);
  int handle_pending();

  // Controller side.
  bool publish_joint_command(const JointCommand& command, int64_t tick);
  bool publish_telemetry(const TickTelemetry& telemetry, const CommandStats& stats, const GuardStats& guard = {});
  bool publish_safety_event(const SafetyEvent& event);
  // Robot side. base_pos / base_lin_vel are the sim's ground truth (zeros on hardware).
  bool publish_robot_state(const RobotState& state, const std::array<double, 3>& base_pos,
                           const std::array<double, 3>& base_lin_vel);

  const LinkStats& stats() const { return stats_; }
  const LcmTopics& topics() const { return topics_; }
  int num_joints() const { return num_joints_; }
  lcm::LCM& lcm() { return lcm_; }

 private:
  static void on_raw_robot_state(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self);
  static void on_raw_joint_command(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self);
  static void on_raw_command(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self);
  static void on_raw_operator(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self);

  // Counts a dropped message and logs it, sparsely once the same channel floods.
  void drop(const std::string& channel, DecodeError error, const char* detail);
  template <typename Msg>
  bool publish_encoded(const std::string& channel, const Msg& msg);

  lcm::LCM lcm_;
  LcmTopics topics_;
  int num_joints_;
  LinkStats stats_;

  RobotStateHandler robot_state_handler_;
  JointCommandHandler joint_command_handler_;
  CommandHandler command_handler_;
  OperatorHandler operator_handler_;

  // Preallocated decode targets and conversion results.
  handoff_lcm::robot_state_t rx_robot_state_;
  handoff_lcm::joint_command_t rx_joint_command_;
  handoff_lcm::command_t rx_command_;
  handoff_lcm::operator_t rx_operator_;
  RobotState robot_state_;
  JointCommand joint_command_;
  OperatorMessage operator_message_;

  // Preallocated encode sources and the byte buffer (LCM::publish(msg) would allocate).
  handoff_lcm::robot_state_t tx_robot_state_;
  handoff_lcm::joint_command_t tx_joint_command_;
  handoff_lcm::tick_telemetry_t tx_telemetry_;
  handoff_lcm::safety_event_t tx_safety_event_;
  std::vector<uint8_t> tx_buffer_;
};

}  // namespace handoff::lcm_transport
