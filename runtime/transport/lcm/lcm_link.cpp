#include "transport/lcm/lcm_link.hpp"

#include "common/log.hpp"
#include "common/yaml_fields.hpp"

namespace handoff::lcm_transport {

namespace {

bool parse_uint(const std::string& text, unsigned long max, unsigned long* out) {
  if (text.empty() || text.size() > 10 || text.find_first_not_of("0123456789") != std::string::npos) return false;
  *out = std::stoul(text);
  return *out <= max;
}

}  // namespace

std::string lcm_url_problem(const std::string& url) {
  const size_t sep = url.find("://");
  if (sep == std::string::npos) return "expected an LCM URL like udpm://239.255.76.67:7667?ttl=0";
  const std::string scheme = url.substr(0, sep);
  if (scheme == "memq" || scheme == "file" || scheme == "tcpq" || scheme == "mpudpm") return "";
  if (scheme != "udpm") return "unknown LCM provider '" + scheme + "' (udpm, mpudpm, memq, file, tcpq)";
  std::string rest = url.substr(sep + 3), options;
  if (const size_t q = rest.find('?'); q != std::string::npos) {
    options = rest.substr(q + 1);
    rest = rest.substr(0, q);
  }
  if (!rest.empty()) {
    const size_t colon = rest.find(':');
    const std::string host = rest.substr(0, colon);
    unsigned long octet[4] = {};
    size_t start = 0;
    for (int i = 0; i < 4; ++i) {
      const size_t dot = i < 3 ? host.find('.', start) : host.size();
      if (dot == std::string::npos || !parse_uint(host.substr(start, dot - start), 255, &octet[i])) {
        return "'" + host + "' is not an IPv4 multicast address";
      }
      start = dot + 1;
    }
    if (start != host.size() + 1) return "'" + host + "' is not an IPv4 multicast address";
    if (octet[0] < 224 || octet[0] > 239) return "'" + host + "' is not a multicast address (224.0.0.0/4)";
    unsigned long port = 0;
    if (colon != std::string::npos && (!parse_uint(rest.substr(colon + 1), 65535, &port) || port == 0)) {
      return "port '" + rest.substr(colon + 1) + "' is not in 1..65535";
    }
  }
  size_t start = 0;
  while (start < options.size()) {
    size_t amp = options.find('&', start);
    if (amp == std::string::npos) amp = options.size();
    const std::string option = options.substr(start, amp - start);
    const size_t eq = option.find('=');
    const std::string key = option.substr(0, eq), value = eq == std::string::npos ? "" : option.substr(eq + 1);
    unsigned long number = 0;
    if (key == "ttl") {
      if (!parse_uint(value, 255, &number)) return "ttl '" + value + "' is not in 0..255";
    } else if (key == "recv_buf_size") {
      if (!parse_uint(value, 1ul << 30, &number)) return "recv_buf_size '" + value + "' is not a byte count";
    } else if (key != "transmit_only") {
      return "unknown udpm option '" + key + "' (ttl, recv_buf_size, transmit_only)";
    }
    start = amp + 1;
  }
  return "";
}

LcmTopics LcmTopics::parse(const YAML::Node& section, const std::string& file) {
  namespace yf = yaml_fields;
  LcmTopics topics;
  if (!section.IsMap()) yf::fail(file, "topics", "expected a mapping");
  yf::reject_unknown(section, {"command", "robot_state", "joint_command", "telemetry", "operator", "safety_event"},
                     "topics", file);
  struct Field { const char* key; std::string* value; };
  const Field fields[] = {
      {"command", &topics.command},           {"robot_state", &topics.robot_state},
      {"joint_command", &topics.joint_command}, {"telemetry", &topics.telemetry},
      {"operator", &topics.operator_request}, {"safety_event", &topics.safety_event},
  };
  for (const Field& field : fields) {
    if (section[field.key]) {
      *field.value = yf::as_string(section[field.key], yf::join("topics", field.key), file);
      if (field.value->empty()) yf::fail(file, yf::join("topics", field.key), "empty topic name");
    }
  }
  return topics;
}

LcmLink::LcmLink(const std::string& url, const LcmTopics& topics, LinkRole role, int num_joints)
    : lcm_(url), topics_(topics), num_joints_(num_joints) {
  if (!lcm_.good()) {
    throw TransportError("cannot open LCM at '" + url +
                         "' (udpm needs a multicast route, e.g. `ip route add 239.0.0.0/8 dev lo`)");
  }
  if (num_joints <= 0) throw TransportError("LcmLink: num_joints must be positive");

  preallocate(num_joints, &rx_robot_state_);
  preallocate(num_joints, &rx_joint_command_);
  preallocate(num_joints, &tx_robot_state_);
  preallocate(num_joints, &tx_joint_command_);
  robot_state_.resize(num_joints);
  joint_command_.resize(num_joints);
  rx_operator_.request.reserve(64);
  operator_message_.request.reserve(64);
  tx_safety_event_.reason.reserve(256);
  tx_buffer_.resize(64 * 1024);

  if (role == LinkRole::kController) {
    lcm_.subscribeFunction(topics_.robot_state, &LcmLink::on_raw_robot_state, this);
    lcm_.subscribeFunction(topics_.command, &LcmLink::on_raw_command, this);
  } else {
    lcm_.subscribeFunction(topics_.joint_command, &LcmLink::on_raw_joint_command, this);
  }
  lcm_.subscribeFunction(topics_.operator_request, &LcmLink::on_raw_operator, this);
}

LcmLink::~LcmLink() = default;

int LcmLink::handle(int timeout_ms) { return lcm_.handleTimeout(timeout_ms); }

int LcmLink::handle_pending() {
  int handled = 0;
  while (true) {
    const int status = lcm_.handleTimeout(0);
    if (status <= 0) return status < 0 ? status : handled;
    ++handled;
  }
}

void LcmLink::drop(const std::string& channel, DecodeError error, const char* detail) {
  switch (error) {
    case DecodeError::kMalformed: ++stats_.malformed; break;
    case DecodeError::kSizeMismatch: ++stats_.size_mismatch; break;
    case DecodeError::kNonFinite: ++stats_.non_finite; break;
    case DecodeError::kInvalidValue: ++stats_.invalid_value; break;
    case DecodeError::kNone: return;
  }
  const int64_t dropped = stats_.dropped();
  // Every drop is counted; only the first few and then every 1000th are printed so a
  // flooding sender cannot stall the control loop on its log.
  if (dropped <= 10 || dropped % 1000 == 0) {
    HLOG_WARN("lcm dropped a message on %s: %s%s%s (%lld dropped so far)", channel.c_str(), to_string(error),
              detail[0] ? ", " : "", detail, static_cast<long long>(dropped));
  }
}

void LcmLink::on_raw_robot_state(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self) {
  DecodeError error = decode_bytes(rbuf->data, static_cast<int>(rbuf->data_size), &self->rx_robot_state_);
  if (error == DecodeError::kNone) error = from_message(self->rx_robot_state_, self->num_joints_, &self->robot_state_);
  if (error != DecodeError::kNone) {
    self->drop(channel, error, error == DecodeError::kSizeMismatch ? "num_joints differs from the robot config" : "");
    return;
  }
  ++self->stats_.robot_states;
  if (self->robot_state_handler_) self->robot_state_handler_(self->robot_state_, self->rx_robot_state_);
}

void LcmLink::on_raw_joint_command(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self) {
  DecodeError error = decode_bytes(rbuf->data, static_cast<int>(rbuf->data_size), &self->rx_joint_command_);
  if (error == DecodeError::kNone) {
    error = from_message(self->rx_joint_command_, self->num_joints_, &self->joint_command_);
  }
  if (error != DecodeError::kNone) {
    self->drop(channel, error, error == DecodeError::kSizeMismatch ? "num_joints differs from the robot config" : "");
    return;
  }
  ++self->stats_.joint_commands;
  if (self->joint_command_handler_) self->joint_command_handler_(self->joint_command_);
}

void LcmLink::on_raw_command(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self) {
  const DecodeError error = decode_bytes(rbuf->data, static_cast<int>(rbuf->data_size), &self->rx_command_);
  if (error != DecodeError::kNone) {
    self->drop(channel, error, "");
    return;
  }
  ++self->stats_.commands;
  CommandVector command{};
  from_message(self->rx_command_, &command);
  if (self->command_handler_) {
    self->command_handler_(command, CommandMeta{utime_to_ns(self->rx_command_.utime), self->rx_command_.seq,
                                                self->rx_command_.source});
  }
}

void LcmLink::on_raw_operator(const lcm::ReceiveBuffer* rbuf, const std::string& channel, LcmLink* self) {
  const DecodeError error = decode_bytes(rbuf->data, static_cast<int>(rbuf->data_size), &self->rx_operator_);
  if (error != DecodeError::kNone) {
    self->drop(channel, error, "");
    return;
  }
  ++self->stats_.operator_requests;
  OperatorMessage& message = self->operator_message_;
  message.time_ns = utime_to_ns(self->rx_operator_.utime);
  message.seq = self->rx_operator_.seq;
  message.source = self->rx_operator_.source;
  message.request = self->rx_operator_.request;
  for (int i = 0; i < 6; ++i) message.args[i] = self->rx_operator_.args[i];
  if (self->operator_handler_) self->operator_handler_(message);
}

template <typename Msg>
bool LcmLink::publish_encoded(const std::string& channel, const Msg& msg) {
  const int size = msg.getEncodedSize();
  // Grows at most a few times (the first large telemetry); never per tick afterwards.
  if (static_cast<size_t>(size) > tx_buffer_.size()) tx_buffer_.resize(static_cast<size_t>(size) * 2);
  const int encoded = msg.encode(tx_buffer_.data(), 0, static_cast<int>(tx_buffer_.size()));
  if (encoded < 0 || lcm_.publish(channel, tx_buffer_.data(), static_cast<unsigned int>(encoded)) != 0) {
    ++stats_.publish_failures;
    return false;
  }
  return true;
}

bool LcmLink::publish_joint_command(const JointCommand& command, int64_t tick) {
  to_message(command, &tx_joint_command_);
  tx_joint_command_.tick = tick;
  return publish_encoded(topics_.joint_command, tx_joint_command_);
}

bool LcmLink::publish_telemetry(const TickTelemetry& telemetry, const CommandStats& stats, const GuardStats& guard) {
  to_message(telemetry, stats, guard, &tx_telemetry_);
  return publish_encoded(topics_.telemetry, tx_telemetry_);
}

bool LcmLink::publish_safety_event(const SafetyEvent& event) {
  to_message(event, &tx_safety_event_);
  return publish_encoded(topics_.safety_event, tx_safety_event_);
}

bool LcmLink::publish_robot_state(const RobotState& state, const std::array<double, 3>& base_pos,
                                  const std::array<double, 3>& base_lin_vel) {
  to_message(state, &tx_robot_state_);
  for (int i = 0; i < 3; ++i) {
    tx_robot_state_.base_pos[i] = base_pos[i];
    tx_robot_state_.base_lin_vel[i] = base_lin_vel[i];
  }
  return publish_encoded(topics_.robot_state, tx_robot_state_);
}

}  // namespace handoff::lcm_transport
