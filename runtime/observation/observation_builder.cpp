#include "observation/observation_builder.hpp"

#include <algorithm>
#include <span>
#include <stdexcept>

namespace handoff {

void ObservationBuilder::configure(const RobotConfig& robot, const PolicyContract& contract) {
  num_joints_ = robot.num_joints();
  num_actions_ = contract.num_actions();
  policy_to_motor_.assign(num_actions_, 0);
  for (int i = 0; i < num_actions_; ++i) {
    const int motor = robot.joint_index(contract.joint_names[i]);
    if (motor < 0) {
      throw ContractError("joint '" + contract.joint_names[i] + "' is not a joint of robot '" + robot.name + "' (" +
                          contract.source_path + ")");
    }
    policy_to_motor_[i] = motor;
  }
  default_pos_ = contract.default_joint_pos;
  zero_action_.assign(num_actions_, 0.0);

  terms_.clear();
  frame_dim_ = 0;
  int max_dim = 0;
  for (const ObservationTermSpec& spec : contract.observation.terms) {
    const TermDefinition* definition = find_observation_term(spec.name);
    if (definition == nullptr) {
      throw ContractError("unknown observation term '" + spec.name + "' (" + contract.source_path + ")");
    }
    if (spec.dim != definition->dim(num_actions_)) {
      throw ContractError("observation term '" + spec.name + "': contract dim " + std::to_string(spec.dim) +
                          " != " + std::to_string(definition->dim(num_actions_)) + " (" + contract.source_path + ")");
    }
    Term term;
    term.build = definition->build;
    term.offset = frame_dim_;
    term.dim = spec.dim;
    term.scale = spec.scale.size() == 1 ? std::vector<double>(spec.dim, spec.scale[0]) : spec.scale;
    term.clip = spec.clip;
    frame_dim_ += spec.dim;
    max_dim = std::max(max_dim, spec.dim);
    terms_.push_back(std::move(term));
  }
  history_length_ = contract.observation.history_length;
  layout_ = contract.observation.history_layout;
  fill_ = contract.observation.history_fill;
  raw_.assign(max_dim, 0.0);
  frame_.assign(frame_dim_, 0.0f);
  history_.assign(static_cast<size_t>(frame_dim_) * history_length_, 0.0f);
  output_.assign(static_cast<size_t>(frame_dim_) * history_length_, 0.0f);
  gait_.configure(contract.gait, contract.control_period_s);
  reset();
}

void ObservationBuilder::reset() {
  // Until the history is full its missing frames are zeros or copies of the first
  // frame, as the contract says (the training framework's convention).
  std::fill(history_.begin(), history_.end(), 0.0f);
  frames_seen_ = 0;
  std::fill(output_.begin(), output_.end(), 0.0f);
  next_ = 0;
  gait_.reset();
}

const std::vector<float>& ObservationBuilder::build(const RobotState& state, const CommandVector& command,
                                                    const double* last_action) {
  if (static_cast<int>(state.q.size()) < num_joints_ || static_cast<int>(state.dq.size()) < num_joints_) {
    throw std::invalid_argument("ObservationBuilder::build: state has fewer joints than the robot config");
  }
  gait_.step(command);

  ObservationContext context;
  context.state = &state;
  context.policy_to_motor = policy_to_motor_.data();
  context.default_pos = default_pos_.data();
  context.last_action = last_action != nullptr ? last_action : zero_action_.data();
  context.num_actions = num_actions_;
  context.command = &command;
  context.gait_phase = gait_.phase();

  for (const Term& term : terms_) {
    std::span<double> raw(raw_.data(), term.dim);
    term.build(context, raw);
    for (int i = 0; i < term.dim; ++i) {
      double value = raw[i] * term.scale[i];
      if (term.clip > 0.0) value = std::clamp(value, -term.clip, term.clip);
      frame_[term.offset + i] = static_cast<float>(value);
    }
  }

  if (frames_seen_ == 0 && fill_ == HistoryFill::kFirstFrame) {
    for (int h = 0; h < history_length_; ++h) {
      std::copy(frame_.begin(), frame_.end(), history_.begin() + static_cast<ptrdiff_t>(h) * frame_dim_);
    }
  }
  ++frames_seen_;
  std::copy(frame_.begin(), frame_.end(), history_.begin() + static_cast<ptrdiff_t>(next_) * frame_dim_);
  next_ = (next_ + 1) % history_length_;

  // Slot (next_ + h) % H holds the h-th oldest frame.
  const int history = history_length_;
  if (layout_ == HistoryLayout::kFrameMajor) {
    for (int h = 0; h < history; ++h) {
      const float* src = history_.data() + static_cast<ptrdiff_t>((next_ + h) % history) * frame_dim_;
      std::copy(src, src + frame_dim_, output_.data() + static_cast<ptrdiff_t>(h) * frame_dim_);
    }
  } else {
    float* dst = output_.data();
    for (const Term& term : terms_) {
      for (int h = 0; h < history; ++h) {
        const float* src = history_.data() + static_cast<ptrdiff_t>((next_ + h) % history) * frame_dim_ + term.offset;
        dst = std::copy(src, src + term.dim, dst);
      }
    }
  }
  return output_;
}

}  // namespace handoff
