#include "transport/dds/dds_link.hpp"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <sstream>
#include <thread>

#include "common/log.hpp"
#include "common/robot_config.hpp"

namespace handoff::dds_transport {

namespace {

int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string dds_error(const char* what, dds_return_t rc) {
  return std::string(what) + ": " + dds_strretcode(rc);
}

}  // namespace

DdsLink::DdsLink(const DdsConfig& config, DdsRole role, int num_joints)
    : config_(config), role_(role), num_joints_(num_joints) {
  if (num_joints < 1 || num_joints > kMotorSlots) {
    throw DdsError(DdsError::Kind::kRefused, "the robot has " + std::to_string(num_joints) +
                                                 " joints; unitree_hg carries at most 35 motor slots");
  }
  state_.resize(num_joints);
  state_.health.resize_motors(num_joints);  // LowState reports temperatures, motorstate, vol, remote
  state_.health.has_remote = true;
  command_.resize(num_joints);
  std::memset(&rx_state_, 0, sizeof(rx_state_));
  std::memset(&tx_state_, 0, sizeof(tx_state_));
  std::memset(&rx_cmd_, 0, sizeof(rx_cmd_));
  std::memset(&tx_cmd_, 0, sizeof(tx_cmd_));

  domain_ = dds_create_domain(static_cast<dds_domainid_t>(config.domain), config.cyclone_config().c_str());
  if (domain_ < 0) {
    throw DdsError(DdsError::Kind::kTransport,
                   dds_error("cannot create the DDS domain", domain_) + " (" + config.describe() +
                       "): does the interface exist (ip -br link)? is the config file readable?");
  }
  participant_ = dds_create_participant(static_cast<dds_domainid_t>(config.domain), nullptr, nullptr);
  if (participant_ < 0) throw DdsError(DdsError::Kind::kTransport, dds_error("dds_create_participant", participant_));
  lowcmd_topic_ = dds_create_topic(participant_, &unitree_hg_msg_dds__LowCmd__desc, config.lowcmd_topic.c_str(),
                                   nullptr, nullptr);
  lowstate_topic_ = dds_create_topic(participant_, &unitree_hg_msg_dds__LowState__desc,
                                     config.lowstate_topic.c_str(), nullptr, nullptr);
  if (lowcmd_topic_ < 0 || lowstate_topic_ < 0) {
    throw DdsError(DdsError::Kind::kTransport, dds_error("dds_create_topic", lowcmd_topic_ < 0 ? lowcmd_topic_
                                                                                                 : lowstate_topic_));
  }

  // Readers keep only the newest sample: a late state or command is worthless. Best
  // effort matches writers of either reliability (the robot's and the SDK's).
  dds_qos_t* reader_qos = dds_create_qos();
  dds_qset_reliability(reader_qos, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(reader_qos, DDS_HISTORY_KEEP_LAST, 1);
  if (const int writers = lowstate_writers(); writers > 1) {
    throw DdsError(DdsError::Kind::kRefused,
                   std::to_string(writers) + " processes publish " + config_.lowstate_topic +
                       ": the robot must be the only one (a second sim bridge, a replayer?); its states would be "
                       "mixed with the robot's");
  }

  dds_qos_t* writer_qos = dds_create_qos();
  dds_qset_reliability(writer_qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(10));
  dds_qset_history(writer_qos, DDS_HISTORY_KEEP_LAST, 1);

  if (role == DdsRole::kController) {
    reader_ = dds_create_reader(participant_, lowstate_topic_, reader_qos, nullptr);
    // Sees every rt/lowcmd writer but ours, for the single-controller check.
    dds_qos_t* probe_qos = dds_create_qos();
    dds_copy_qos(probe_qos, reader_qos);
    dds_qset_ignorelocal(probe_qos, DDS_IGNORELOCAL_PARTICIPANT);
    lowcmd_probe_ = dds_create_reader(participant_, lowcmd_topic_, probe_qos, nullptr);
    dds_delete_qos(probe_qos);
    // The writer is created by start_controller, after the checks.
  } else {
    reader_ = dds_create_reader(participant_, lowcmd_topic_, reader_qos, nullptr);
    writer_ = dds_create_writer(participant_, lowstate_topic_, writer_qos, nullptr);
  }
  // Kept for the controller's writer.
  dds_delete_qos(reader_qos);
  dds_delete_qos(writer_qos);
  if (reader_ < 0 || writer_ < 0 || lowcmd_probe_ < 0) {
    throw DdsError(DdsError::Kind::kTransport, "cannot create the DDS readers/writers");
  }
  waitset_ = dds_create_waitset(participant_);
  readcond_ = dds_create_readcondition(reader_, DDS_ANY_STATE);
  if (waitset_ < 0 || readcond_ < 0 || dds_waitset_attach(waitset_, readcond_, reader_) < 0) {
    throw DdsError(DdsError::Kind::kTransport, "cannot create the DDS waitset");
  }
}

DdsLink::~DdsLink() {
  if (domain_ > 0) dds_delete(domain_);  // deletes everything created in it
}

void DdsLink::start_controller(const std::function<void(const std::string&)>& log) {
  const int64_t deadline = now_ns() + static_cast<int64_t>(config_.discovery_timeout_s * 1e9);
  log("waiting for " + config_.lowstate_topic + " (" + config_.describe() + ")");
  // First valid LowState: handle() keeps it for later dispatch while starting.
  while (!have_first_state_) {
    const int64_t left = deadline - now_ns();
    if (left <= 0) {
      const int writers = lowstate_writers();
      std::ostringstream msg;
      if (writers == 0) {
        msg << "no " << config_.lowstate_topic << " publisher discovered within " << config_.discovery_timeout_s
            << " s on " << config_.describe()
            << ". Is the robot (or handoff-sim-bridge --transport dds) running on this domain? Does "
               "transport.dds.interface name the NIC on the robot's network (ip -br addr)? Without multicast "
               "the peer list must hold the robot's address; with it, the network must pass multicast.";
      } else {
        msg << "discovered " << writers << " " << config_.lowstate_topic << " publisher(s) but received no valid "
            << "LowState within " << config_.discovery_timeout_s << " s (" << stats_.crc_failures
            << " CRC failures, " << stats_.non_finite + stats_.invalid_value << " invalid): "
            << "is it really a unitree_hg robot, and is the network dropping large UDP packets?";
      }
      throw DdsError(DdsError::Kind::kTransport, msg.str());
    }
    if (handle(static_cast<int>(std::min<int64_t>(left / 1'000'000 + 1, 100))) < 0) {
      throw DdsError(DdsError::Kind::kTransport, "DDS take failed while waiting for the robot");
    }
  }
  if (config_.mode_machine >= 0 && mode_machine_ != config_.mode_machine) {
    throw DdsError(DdsError::Kind::kRefused,
                   "robot variant mismatch: the robot reports mode_machine " + std::to_string(mode_machine_) +
                       " but this configuration is for mode_machine " + std::to_string(config_.mode_machine) +
                       " (transport.dds.mode_machine); refusing to command a different robot");
  }
  log("first LowState: mode_machine " + std::to_string(mode_machine_) + " as configured");

  // Another controller's writer is usually discovered together with the robot's;
  // give discovery a little longer before trusting "none".
  const int64_t exclusive_until = now_ns() + static_cast<int64_t>(config_.exclusive_check_s * 1e9);
  while (lowcmd_writers() == 0 && now_ns() < exclusive_until) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (const int others = lowcmd_writers(); others > 0) {
    throw DdsError(DdsError::Kind::kRefused,
                   "another process already publishes " + config_.lowcmd_topic + " (" + std::to_string(others) +
                       " writer(s)): release the onboard motion service (the operator's step) or stop the other "
                       "controller; two controllers fight over the motors");
  }

  dds_qos_t* writer_qos = dds_create_qos();
  dds_qset_reliability(writer_qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(10));
  dds_qset_history(writer_qos, DDS_HISTORY_KEEP_LAST, 1);
  writer_ = dds_create_writer(participant_, lowcmd_topic_, writer_qos, nullptr);
  dds_delete_qos(writer_qos);
  if (writer_ < 0) throw DdsError(DdsError::Kind::kTransport, dds_error("cannot create the LowCmd writer", writer_));
  // Publish only once the robot's rt/lowcmd reader has matched: the first commands
  // would otherwise go nowhere.
  dds_publication_matched_status_t matched{};
  const int64_t match_deadline = now_ns() + static_cast<int64_t>(config_.discovery_timeout_s * 1e9);
  while (dds_get_publication_matched_status(writer_, &matched) == DDS_RETCODE_OK && matched.current_count == 0) {
    if (now_ns() > match_deadline) {
      throw DdsError(DdsError::Kind::kTransport,
                     "the robot publishes " + config_.lowstate_topic + " but no " + config_.lowcmd_topic +
                         " reader matched our writer within " + std::to_string(config_.discovery_timeout_s) +
                         " s: a QoS or type-name mismatch (unitree_hg::msg::dds_::LowCmd_)?");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  log(config_.lowcmd_topic + " writer matched " + std::to_string(matched.current_count) + " reader(s)");
}

int DdsLink::lowcmd_writers() const {
  const dds_entity_t reader = role_ == DdsRole::kController ? lowcmd_probe_ : reader_;
  dds_subscription_matched_status_t status{};
  if (dds_get_subscription_matched_status(reader, &status) != DDS_RETCODE_OK) return -1;
  return static_cast<int>(status.current_count);
}

int DdsLink::lowstate_writers() const {
  if (role_ != DdsRole::kController) return -1;
  dds_subscription_matched_status_t status{};
  if (dds_get_subscription_matched_status(reader_, &status) != DDS_RETCODE_OK) return -1;
  return static_cast<int>(status.current_count);
}

int DdsLink::handle(int timeout_ms) {
  if (first_state_pending_ && state_handler_) {
    // The state start_controller consumed, delivered once handlers are set.
    first_state_pending_ = false;
    state_handler_(state_, rx_state_);
    return 1;
  }
  if (timeout_ms > 0) {
    const dds_return_t rc = dds_waitset_wait(waitset_, nullptr, 0, DDS_MSECS(timeout_ms));
    if (rc < 0) return -1;
    if (rc == 0) return 0;
  }
  return role_ == DdsRole::kController ? take_states() : take_commands();
}

void DdsLink::drop(const char* what, DdsDecodeError error) {
  switch (error) {
    case DdsDecodeError::kCrc:
      ++stats_.crc_failures;
      ++stats_.crc_failure_run;
      crc_failure_peak_ = std::max(crc_failure_peak_, stats_.crc_failure_run);
      break;
    case DdsDecodeError::kNonFinite: ++stats_.non_finite; break;
    default: ++stats_.invalid_value; break;
  }
  // First few, then every 1000th: a flood must not flood the log too.
  const int64_t n = stats_.dropped();
  if (drops_logged_ < 5 || n % 1000 == 0) {
    ++drops_logged_;
    HLOG_WARN("dds dropped %s: %s (%lld dropped so far)", what, to_string(error), static_cast<long long>(n));
  }
}

int DdsLink::take_states() {
  int handled = 0;
  for (;;) {
    void* samples[1] = {&rx_state_};
    dds_sample_info_t info[1];
    std::memset(&rx_state_, 0, sizeof(rx_state_));  // padding stays zero for the CRC
    const dds_return_t n = dds_take(reader_, samples, info, 1, 1);
    if (n < 0) return -1;
    if (n == 0) break;
    if (!info[0].valid_data) continue;
    const DdsDecodeError error = from_lowstate(rx_state_, num_joints_, &state_);
    if (error != DdsDecodeError::kNone) {
      drop("LowState", error);
      continue;
    }
    stats_.crc_failure_run = 0;
    ++stats_.states;
    ++handled;
    mode_machine_ = rx_state_.mode_machine;
    if (!have_first_state_) {
      have_first_state_ = true;
      first_state_pending_ = true;
      continue;  // start_controller's; dispatched by a later handle()
    }
    first_state_pending_ = false;
    if (state_handler_) state_handler_(state_, rx_state_);
  }
  return handled;
}

int DdsLink::take_commands() {
  int handled = 0;
  for (;;) {
    void* samples[1] = {&rx_cmd_};
    dds_sample_info_t info[1];
    std::memset(&rx_cmd_, 0, sizeof(rx_cmd_));
    const dds_return_t n = dds_take(reader_, samples, info, 1, 1);
    if (n < 0) return -1;
    if (n == 0) break;
    if (!info[0].valid_data) continue;
    uint32_t tick_echo = 0;
    // As the motor drivers do: a LowCmd with a bad CRC is ignored.
    const DdsDecodeError error = from_lowcmd(rx_cmd_, num_joints_, &command_, &tick_echo);
    if (error != DdsDecodeError::kNone) {
      drop("LowCmd", error);
      continue;
    }
    stats_.crc_failure_run = 0;
    ++stats_.commands;
    ++handled;
    if (command_handler_) command_handler_(command_, tick_echo);
  }
  return handled;
}

bool DdsLink::publish_joint_command(const JointCommand& command, uint32_t tick_echo) {
  if (role_ != DdsRole::kController || writer_ <= 0) return false;
  to_lowcmd(command, static_cast<uint8_t>(config_.mode_pr), mode_machine_, tick_echo, &tx_cmd_);
  if (dds_write(writer_, &tx_cmd_) < 0) {
    ++stats_.publish_failures;
    return false;
  }
  return true;
}

bool DdsLink::publish_robot_state(const RobotState& state, bool corrupt_crc) {
  if (role_ != DdsRole::kRobot) return false;
  to_lowstate(state, static_cast<uint8_t>(config_.mode_machine < 0 ? 0 : config_.mode_machine), &tx_state_);
  if (corrupt_crc) tx_state_.crc ^= 0x5A5A5A5Au;
  if (dds_write(writer_, &tx_state_) < 0) {
    ++stats_.publish_failures;
    return false;
  }
  return true;
}

}  // namespace handoff::dds_transport
