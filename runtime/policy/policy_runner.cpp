#include "policy/policy_runner.hpp"

#include <algorithm>

#include "policy/ort_env.hpp"

namespace handoff {

namespace {

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string text = "[";
  for (size_t i = 0; i < shape.size(); ++i) text += (i ? ", " : "") + std::to_string(shape[i]);
  return text + "]";
}

// Graph dims may be symbolic (-1, e.g. a batch axis); those match anything.
bool shape_matches(const std::vector<int64_t>& graph, const std::vector<int64_t>& contract) {
  if (graph.size() != contract.size()) return false;
  for (size_t i = 0; i < graph.size(); ++i) {
    if (graph[i] >= 0 && graph[i] != contract[i]) return false;
  }
  return true;
}

void check_port(const std::string& kind, const std::string& graph_name, Ort::TypeInfo type_info,
                const std::string& contract_name, const std::vector<int64_t>& contract_shape,
                const PolicyContract& contract) {
  const std::string where = " (" + contract.source_path + ", model " + contract.onnx_path + ")";
  if (graph_name != contract_name) {
    throw ContractError("ONNX " + kind + " name '" + graph_name + "' != contract '" + contract_name + "'" + where);
  }
  if (type_info.GetONNXType() != ONNX_TYPE_TENSOR) {
    throw ContractError("ONNX " + kind + " '" + graph_name + "' is not a tensor" + where);
  }
  auto tensor = type_info.GetTensorTypeAndShapeInfo();
  if (tensor.GetElementType() != ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT) {
    throw ContractError("ONNX " + kind + " '" + graph_name + "' is not float32" + where);
  }
  const std::vector<int64_t> shape = tensor.GetShape();
  if (!shape_matches(shape, contract_shape)) {
    throw ContractError("ONNX " + kind + " '" + graph_name + "' shape " + shape_text(shape) + " != contract " +
                        shape_text(contract_shape) + where);
  }
}

}  // namespace

struct PolicyRunner::Impl {
  std::unique_ptr<Ort::Session> session;
  std::string onnx_path, input_name, output_name;
  const char* input_names[1] = {nullptr};
  const char* output_names[1] = {nullptr};
  std::vector<int64_t> input_shape, output_shape;
  std::vector<float> input, output;
  Ort::Value input_value{nullptr}, output_value{nullptr};
  Ort::RunOptions run_options{nullptr};
  std::unique_ptr<Ort::IoBinding> binding;
};

PolicyRunner::PolicyRunner() : impl_(std::make_unique<Impl>()) {}
PolicyRunner::~PolicyRunner() = default;

void PolicyRunner::load(const PolicyContract& contract) {
  if (contract.onnx_path.empty()) {
    throw ContractError("contract '" + contract.name + "' names no ONNX file (" + contract.source_path + ")");
  }
  auto next = std::make_unique<Impl>();
  try {
    next->session = std::make_unique<Ort::Session>(ort_env(), contract.onnx_path.c_str(),
                                                   single_thread_session_options());
  } catch (const Ort::Exception& e) {
    throw ContractError("cannot load ONNX model " + contract.onnx_path + ": " + e.what() + " (" +
                        contract.source_path + ")");
  }
  Ort::Session& session = *next->session;
  if (session.GetInputCount() != 1 || session.GetOutputCount() != 1) {
    throw ContractError("ONNX model " + contract.onnx_path + " has " + std::to_string(session.GetInputCount()) +
                        " inputs and " + std::to_string(session.GetOutputCount()) +
                        " outputs; the contract expects 1 and 1 (" + contract.source_path + ")");
  }
  Ort::AllocatorWithDefaultOptions allocator;
  next->input_name = session.GetInputNameAllocated(0, allocator).get();
  next->output_name = session.GetOutputNameAllocated(0, allocator).get();
  check_port("input", next->input_name, session.GetInputTypeInfo(0), contract.input_name, contract.input_shape,
             contract);
  check_port("output", next->output_name, session.GetOutputTypeInfo(0), contract.output_name,
             contract.output_shape, contract);

  next->onnx_path = contract.onnx_path;
  next->input_names[0] = next->input_name.c_str();
  next->output_names[0] = next->output_name.c_str();
  next->input_shape = contract.input_shape;
  next->output_shape = contract.output_shape;
  next->input.assign(static_cast<size_t>(contract.input_shape[0] * contract.input_shape[1]), 0.0f);
  next->output.assign(static_cast<size_t>(contract.output_shape[0] * contract.output_shape[1]), 0.0f);
  Ort::MemoryInfo memory = Ort::MemoryInfo::CreateCpu(OrtArenaAllocator, OrtMemTypeDefault);
  next->input_value = Ort::Value::CreateTensor<float>(memory, next->input.data(), next->input.size(),
                                                      next->input_shape.data(), next->input_shape.size());
  next->output_value = Ort::Value::CreateTensor<float>(memory, next->output.data(), next->output.size(),
                                                       next->output_shape.data(), next->output_shape.size());
  next->run_options = Ort::RunOptions();
  // Bound once: Run(binding) skips the per-call name lookups of the pointer overload.
  next->binding = std::make_unique<Ort::IoBinding>(session);
  next->binding->BindInput(next->input_names[0], next->input_value);
  next->binding->BindOutput(next->output_names[0], next->output_value);
  impl_ = std::move(next);
  run();  // warm-up: ORT plans and allocates its buffers on the first run, not on the control tick
  std::fill(impl_->output.begin(), impl_->output.end(), 0.0f);
}

bool PolicyRunner::loaded() const { return impl_->session != nullptr; }

float* PolicyRunner::input() { return impl_->input.data(); }
const float* PolicyRunner::output() const { return impl_->output.data(); }
int PolicyRunner::input_dim() const { return static_cast<int>(impl_->input.size()); }
int PolicyRunner::output_dim() const { return static_cast<int>(impl_->output.size()); }
const std::string& PolicyRunner::onnx_path() const { return impl_->onnx_path; }

void PolicyRunner::run() {
  if (!impl_->session) throw std::logic_error("PolicyRunner::run before load");
  impl_->session->Run(impl_->run_options, *impl_->binding);
}

void PolicyRunner::run(const float* obs, float* actions) {
  std::copy(obs, obs + impl_->input.size(), impl_->input.begin());
  run();
  std::copy(impl_->output.begin(), impl_->output.end(), actions);
}

}  // namespace handoff
