// Python bindings: the same controller code the robot runs, in-process, so Python
// evaluation and training step the deployment path with no IPC.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>

#include "common/data_dir.hpp"
#include "common/log.hpp"
#include "contract/policy_contract.hpp"
#include "common/robot_config.hpp"
#include "common/types.hpp"
#include "common/version.hpp"
#include "controller/controller.hpp"
#include "observation/observation_builder.hpp"

namespace py = pybind11;
using namespace handoff;
void bind_cop_filter(py::module_& m);  // bind_cop_filter.cpp
void bind_sim(py::module_& m);         // bind_sim.cpp
void bind_diff_ik(py::module_& m);     // bind_diff_ik.cpp (after bind_sim: extends EpisodeStepper)
void bind_collector(py::module_& m);   // bind_collector.cpp
void bind_runtime_file(py::module_& m);  // bind_runtime_file.cpp

namespace {

std::vector<double> to_vector(const py::array_t<double, py::array::c_style | py::array::forcecast>& a,
                              size_t expected, const char* what) {
  if (static_cast<size_t>(a.size()) != expected) {
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(expected) +
                                " values, got " + std::to_string(a.size()));
  }
  return std::vector<double>(a.data(), a.data() + a.size());
}

template <size_t N>
std::array<double, N> to_array(const py::array_t<double, py::array::c_style | py::array::forcecast>& a,
                               const char* what) {
  if (static_cast<size_t>(a.size()) != N) {
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(N) + " values, got " +
                                std::to_string(a.size()));
  }
  std::array<double, N> out{};
  std::copy(a.data(), a.data() + N, out.begin());
  return out;
}

py::array_t<double> as_numpy(const std::vector<double>& v) { return py::array_t<double>(v.size(), v.data()); }

OperatorRequest parse_request(const std::string& text) {
  OperatorRequest r;
  if (!parse_operator_request(text, &r)) throw std::invalid_argument("unknown operator request '" + text + "'");
  return r;
}

}  // namespace

PYBIND11_MODULE(_runtime, m) {
  m.doc() = "handoff C++ runtime: robot config, policy contract, observation builder and controller";
  // The build's version, commit and date: the same string the executables' --version print.
  m.def("version", [] { return std::string(handoff::version_string()); });
  // `pkg:` and `mjlab:` references resolve among this interpreter's packages, as
  // handoff_tools.policy.contract's do, not in the venv this module was built against.
  set_fallback_site_packages(py::module_::import("sysconfig").attr("get_paths")()["purelib"].cast<std::string>());
  // In-process batches (evaluation, tasks, the collector) build a controller per episode: its
  // start-up notes would repeat hundreds of times, so this process logs warnings and errors
  // (every refusal among them) unless asked for more.
  handoff::logging::set_tag("python");
  handoff::logging::set_level(handoff::logging::Level::kWarning);
  m.def(
      "set_log_level",
      [](const std::string& name) {
        handoff::logging::Level level;
        if (!handoff::logging::parse_level(name, &level)) {
          throw py::value_error("log level '" + name + "': expected err, warning, notice, info or debug");
        }
        handoff::logging::set_level(level);
      },
      py::arg("name"), "The C++ library's log level in this process (default warning).");

  // pybind11 tries translators newest first, so the base goes first and the Python
  // ContractError subclasses ConfigError, as in C++. The base is the tooling's own
  // ConfigError, so a bad file read here is caught and reported like any other.
  auto config_error = py::register_exception<ConfigError>(
      m, "ConfigError", py::module_::import("handoff_tools.errors").attr("ConfigError"));
  py::register_exception<ContractError>(m, "ContractError", config_error.ptr());

  py::enum_<SafetyMode>(m, "SafetyMode")
      .value("PASSIVE", SafetyMode::kPassive)
      .value("STAND_UP", SafetyMode::kStandUp)
      .value("POLICY", SafetyMode::kPolicy)
      .value("DAMP", SafetyMode::kDamp);

  py::enum_<CommandStatus>(m, "CommandStatus")
      .value("ACCEPTED", CommandStatus::kAccepted)
      .value("CLAMPED", CommandStatus::kClamped)
      .value("REJECTED", CommandStatus::kRejected);

  py::class_<handoff::PayloadMass>(m, "PayloadMass")
      .def_readonly("name", &handoff::PayloadMass::name)
      .def_readonly("body", &handoff::PayloadMass::body)
      .def_readonly("mass", &handoff::PayloadMass::mass)
      .def_readonly("pos", &handoff::PayloadMass::pos)
      .def_readonly("half_size", &handoff::PayloadMass::half_size);

  py::class_<RobotConfig>(m, "RobotConfig")
      .def_static("load", &RobotConfig::load, py::arg("yaml_path"))
      .def_readonly("payload_enabled", &RobotConfig::payload_enabled)
      .def_readonly("payload", &RobotConfig::payload)
      .def_readonly("name", &RobotConfig::name)
      .def_readonly("default_root_height", &RobotConfig::default_root_height)
      .def_property_readonly("num_joints", &RobotConfig::num_joints)
      .def_property_readonly("joint_names", &RobotConfig::joint_names)
      .def_property_readonly("default_pose", [](const RobotConfig& r) { return as_numpy(r.default_pose()); });

  py::class_<PolicyContract>(m, "PolicyContract")
      .def_static("load", &PolicyContract::load, py::arg("path"))
      .def_readonly("name", &PolicyContract::name)
      .def_readonly("robot", &PolicyContract::robot)
      .def_readonly("onnx_path", &PolicyContract::onnx_path)
      .def_readonly("input_name", &PolicyContract::input_name)
      .def_readonly("output_name", &PolicyContract::output_name)
      .def_readonly("control_period_s", &PolicyContract::control_period_s)
      .def_readonly("joint_names", &PolicyContract::joint_names)
      .def_property_readonly("num_actions", &PolicyContract::num_actions)
      .def_property_readonly("observation_dim", [](const PolicyContract& c) { return c.observation.total_dim(); })
      .def("validate_against", &PolicyContract::validate_against, py::arg("robot"));

  py::class_<ControllerConfig>(m, "ControllerConfig")
      .def(py::init<>())
      .def_readwrite("tracker_rate_hz", &ControllerConfig::tracker_rate_hz)
      .def_readwrite("command_timeout_s", &ControllerConfig::command_timeout_s)
      .def_readwrite("command_decay_s", &ControllerConfig::command_decay_s)
      .def_readwrite("stand_up_duration_s", &ControllerConfig::stand_up_duration_s)
      .def_readwrite("auto_policy_after_stand_up", &ControllerConfig::auto_policy_after_stand_up)
      .def_readwrite("damping_kd_scale", &ControllerConfig::damping_kd_scale)
      .def_readwrite("cop_filter", &ControllerConfig::cop_filter);

  py::class_<RobotState>(m, "RobotState")
      .def(py::init([](int num_joints) {
             RobotState s;
             s.resize(num_joints);
             return s;
           }),
           py::arg("num_joints"))
      .def_readwrite("time_ns", &RobotState::time_ns)
      .def_readwrite("tick", &RobotState::tick)
      .def_property(
          "imu_quat_wxyz", [](const RobotState& s) { return s.imu.quat_wxyz; },
          [](RobotState& s, py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            s.imu.quat_wxyz = to_array<4>(v, "imu_quat_wxyz");
          })
      .def_property(
          "imu_gyro", [](const RobotState& s) { return s.imu.gyro; },
          [](RobotState& s, py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            s.imu.gyro = to_array<3>(v, "imu_gyro");
          })
      .def_property(
          "imu_accel", [](const RobotState& s) { return s.imu.accel; },
          [](RobotState& s, py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            s.imu.accel = to_array<3>(v, "imu_accel");
          })
      .def_property(
          "q", [](const RobotState& s) { return as_numpy(s.q); },
          [](RobotState& s, py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            s.q = to_vector(v, s.q.size(), "q");
          })
      .def_property(
          "dq", [](const RobotState& s) { return as_numpy(s.dq); },
          [](RobotState& s, py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            s.dq = to_vector(v, s.dq.size(), "dq");
          })
      .def_property(
          "tau", [](const RobotState& s) { return as_numpy(s.tau); },
          [](RobotState& s, py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            s.tau = to_vector(v, s.tau.size(), "tau");
          });

  py::class_<JointCommand>(m, "JointCommand")
      .def_readonly("time_ns", &JointCommand::time_ns)
      .def_readonly("tick", &JointCommand::tick)
      .def_property_readonly("q", [](const JointCommand& c) { return as_numpy(c.q); })
      .def_property_readonly("dq", [](const JointCommand& c) { return as_numpy(c.dq); })
      .def_property_readonly("kp", [](const JointCommand& c) { return as_numpy(c.kp); })
      .def_property_readonly("kd", [](const JointCommand& c) { return as_numpy(c.kd); })
      .def_property_readonly("tau_ff", [](const JointCommand& c) { return as_numpy(c.tau_ff); });

  py::class_<SafetyEvent>(m, "SafetyEvent")
      .def_readonly("time_ns", &SafetyEvent::time_ns)
      .def_readonly("tick", &SafetyEvent::tick)
      .def_readonly("from_mode", &SafetyEvent::from)
      .def_readonly("to_mode", &SafetyEvent::to)
      .def_readonly("reason", &SafetyEvent::reason);

  py::class_<TickTelemetry>(m, "TickTelemetry")
      .def_readonly("time_ns", &TickTelemetry::time_ns)
      .def_readonly("tick", &TickTelemetry::tick)
      .def_readonly("mode", &TickTelemetry::mode)
      .def_readonly("policy_ran", &TickTelemetry::policy_ran)
      .def_readonly("command", &TickTelemetry::command)
      .def_property_readonly("action", [](const TickTelemetry& t) { return as_numpy(t.action); })
      .def_property_readonly("joint_target", [](const TickTelemetry& t) { return as_numpy(t.joint_target); })
      .def_property_readonly("observation",
                             [](const TickTelemetry& t) {
                               return py::array_t<float>(t.observation.size(), t.observation.data());
                             })
      .def_readonly("obs_us", &TickTelemetry::obs_us)
      .def_readonly("policy_us", &TickTelemetry::policy_us)
      .def_readonly("tick_us", &TickTelemetry::tick_us)
      .def_readonly("overruns", &TickTelemetry::overruns)
      .def_readonly("cop", &TickTelemetry::cop)
      .def_readonly("composite", &TickTelemetry::composite)
      .def_readonly("wbc", &TickTelemetry::wbc)
      .def_readonly("wbc_us", &TickTelemetry::wbc_us);

  py::class_<WbcStatus>(m, "WbcStatus")
      .def_property_readonly("mode", [](const WbcStatus& s) { return std::string(to_string(s.mode)); })
      .def_property_readonly("hold", [](const WbcStatus& s) { return std::string(to_string(s.hold)); })
      .def_readonly("blend", &WbcStatus::blend)
      .def_readonly("height_target", &WbcStatus::height_target)
      .def_readonly("pelvis_height", &WbcStatus::pelvis_height)
      .def_readonly("ik_error", &WbcStatus::ik_error)
      .def_readonly("wrist_targets_rejected", &WbcStatus::wrist_targets_rejected);

  py::class_<CommandStats>(m, "CommandStats")
      .def_readonly("accepted", &CommandStats::accepted)
      .def_readonly("rejected", &CommandStats::rejected)
      .def_readonly("clamped", &CommandStats::clamped);

  py::class_<Controller>(m, "Controller")
      .def(py::init<>())
      .def("configure", &Controller::configure, py::arg("robot"), py::arg("contract"), py::arg("config"))
      .def("activate", &Controller::activate, py::arg("time_ns"))
      .def("deactivate", &Controller::deactivate)
      .def("update", &Controller::update, py::arg("time_ns"), py::arg("period_ns"), py::arg("state"),
           py::return_value_policy::reference_internal)
      .def(
          "set_command",
          [](Controller& c, py::array_t<double, py::array::c_style | py::array::forcecast> command,
             int64_t time_ns) { return c.set_command(to_array<kCommandDim>(command, "command"), time_ns); },
          py::arg("command"), py::arg("time_ns"))
      .def(
          "request",
          [](Controller& c, const std::string& request, int64_t time_ns, const std::string& reason) {
            c.request(parse_request(request), time_ns, reason);
          },
          py::arg("request"), py::arg("time_ns"), py::arg("reason") = "operator")
      .def_property_readonly("mode", &Controller::mode)
      .def_property_readonly("telemetry", &Controller::telemetry, py::return_value_policy::reference_internal)
      .def_property_readonly("command_stats", &Controller::command_stats,
                             py::return_value_policy::reference_internal)
      .def("pop_events", [](Controller& c) {
        std::vector<SafetyEvent> events;
        SafetyEvent e;
        while (c.pop_event(&e)) events.push_back(e);
        return events;
      });

  py::class_<ObservationBuilder>(m, "ObservationBuilder")
      .def(py::init<>())
      .def("configure", &ObservationBuilder::configure, py::arg("robot"), py::arg("contract"))
      .def("reset", &ObservationBuilder::reset)
      .def_property_readonly("frame_dim", &ObservationBuilder::frame_dim)
      .def_property_readonly("total_dim", &ObservationBuilder::total_dim)
      .def(
          "build",
          [](ObservationBuilder& b, const RobotState& state,
             py::array_t<double, py::array::c_style | py::array::forcecast> command,
             py::array_t<double, py::array::c_style | py::array::forcecast> last_action) {
            const auto cmd = to_array<kCommandDim>(command, "command");
            // build() reads num_actions values and every joint of the state: check, never overread.
            const size_t actions = static_cast<size_t>(b.num_actions());
            if (last_action.ndim() != 1 || static_cast<size_t>(last_action.size()) != actions) {
              throw py::value_error("last_action must be a 1-D array of " + std::to_string(actions) +
                                    " values, got shape of size " + std::to_string(last_action.size()));
            }
            const size_t joints = static_cast<size_t>(b.num_joints());
            if (state.q.size() != joints || state.dq.size() != joints) {
              throw py::value_error("state.q and state.dq must hold " + std::to_string(joints) + " joints, got " +
                                    std::to_string(state.q.size()) + " and " + std::to_string(state.dq.size()));
            }
            const auto& obs = b.build(state, cmd, last_action.data());
            return py::array_t<float>(obs.size(), obs.data());
          },
          py::arg("state"), py::arg("command"), py::arg("last_action"));
  bind_cop_filter(m);
  bind_runtime_file(m);
  bind_sim(m);
  bind_diff_ik(m);
  bind_collector(m);
}
