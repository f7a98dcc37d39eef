// One process-wide ONNX Runtime environment and small helpers shared by the
// contract loader (ONNX metadata) and the policy runner.
#pragma once

#include <onnxruntime_cxx_api.h>

#include <optional>
#include <string>

namespace handoff {

// The headers are ORT API v21 and the wheel's runtime is newer; the C++ wrapper's
// static initialisation asks for ORT_API_VERSION (21), which newer runtimes serve.
// ort_env() checks that the API pointer is valid before anything else uses it.
Ort::Env& ort_env();

// Session options for deterministic, single-threaded inference on the control thread.
Ort::SessionOptions single_thread_session_options();

// Value of a custom metadata_props entry, or nullopt when the model has none.
std::optional<std::string> read_onnx_metadata(const std::string& onnx_path, const std::string& key);

}  // namespace handoff
