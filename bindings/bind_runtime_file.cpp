// Python bindings of the runtime YAML's loader: the tooling reads config/runtime/*.yaml
// through the loader handoff-runtime and handoff-sim-bridge use, so a file is valid for
// all of them or refused by all with the same message (ConfigError).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "runtime_file/runtime_file.hpp"

namespace py = pybind11;
using handoff::RuntimeFile;

void bind_runtime_file(py::module_& m) {
  using handoff::lcm_transport::LcmTopics;
  py::class_<LcmTopics>(m, "LcmTopics")
      .def(py::init<>(), "The topic names a runtime YAML without `topics:` gets.")
      .def_readonly("command", &LcmTopics::command)
      .def_readonly("robot_state", &LcmTopics::robot_state)
      .def_readonly("joint_command", &LcmTopics::joint_command)
      .def_readonly("telemetry", &LcmTopics::telemetry)
      .def_readonly("operator", &LcmTopics::operator_request)
      .def_readonly("safety_event", &LcmTopics::safety_event);

  py::class_<handoff::TransportSettings>(m, "TransportSettings")
      .def_readonly("kind", &handoff::TransportSettings::kind)
      .def_readonly("url", &handoff::TransportSettings::url)
      .def_readonly("lockstep", &handoff::TransportSettings::lockstep);

  py::class_<handoff::RealtimeOptions>(m, "RealtimeOptions")
      .def_readonly("realtime_priority", &handoff::RealtimeOptions::priority)
      .def_readonly("cpu", &handoff::RealtimeOptions::cpu);

  py::class_<RuntimeFile>(m, "RuntimeFile")
      .def_static("load", &RuntimeFile::load, py::arg("path"), "Reads and validates a runtime YAML; raises ConfigError.")
      .def_readonly("path", &RuntimeFile::path)
      .def_readonly("robot", &RuntimeFile::robot_path)
      .def_readonly("policy", &RuntimeFile::policy_path)
      // The bound ControllerConfig, its fields writable: evaluation overrides one
      // (cop_filter.enabled) before configuring a controller with it.
      .def_readonly("controller", &RuntimeFile::controller)
      .def_readonly("transport", &RuntimeFile::transport)
      .def_readonly("topics", &RuntimeFile::topics)
      .def_readonly("loop", &RuntimeFile::realtime);
}
