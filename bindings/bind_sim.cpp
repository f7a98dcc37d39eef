// Python bindings of the C++ episode stepper: the bridge's MujocoSim stepping the
// Controller for N ticks per call (python/handoff_tools/eval/episode.py, `cpp_stepper`).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <stdexcept>
#include <string>

#include "episode/episode_stepper.hpp"

namespace py = pybind11;
using handoff::EpisodeStepper;

namespace {
using Arr = py::array_t<double, py::array::c_style | py::array::forcecast>;
using OutArr = py::array_t<double, py::array::c_style>;
using ModeArr = py::array_t<int8_t, py::array::c_style>;

handoff::CommandVector command(const Arr& a) {
  if (a.size() != handoff::kCommandDim) {
    throw std::invalid_argument("command: expected " + std::to_string(handoff::kCommandDim) + " values, got " +
                                std::to_string(a.size()));
  }
  handoff::CommandVector c{};
  std::copy(a.data(), a.data() + handoff::kCommandDim, c.begin());
  return c;
}

// A writable buffer with at least `rows` rows of `cols` columns, or null for None.
template <typename T>
T* rows(const py::object& o, py::ssize_t n, py::ssize_t cols, const char* what) {
  if (o.is_none()) return nullptr;
  auto a = py::cast<py::array_t<T, py::array::c_style>>(o);
  if (a.ptr() != o.ptr()) throw std::invalid_argument(std::string(what) + ": wrong dtype or not C-contiguous");
  if (!a.writeable() || a.size() < n * cols || (cols > 1 && (a.ndim() != 2 || a.shape(1) != cols))) {
    throw std::invalid_argument(std::string(what) + ": needs a writable C-contiguous buffer of >= " +
                                std::to_string(n) + " x " + std::to_string(cols));
  }
  return a.mutable_data();
}
}  // namespace

void bind_sim(py::module_& m) {
  py::register_exception<handoff::SimError>(m, "SimError");

  // The bridge's band defaults, so the Python run protocol (handoff_tools.run_protocol) reads
  // them instead of keeping copies.
  py::class_<handoff::MujocoSimOptions>(m, "MujocoSimOptions", "The sim bridge's options (band fields, read only).")
      .def(py::init<>())
      .def_readonly("band_stiffness", &handoff::MujocoSimOptions::band_stiffness)
      .def_readonly("band_damping", &handoff::MujocoSimOptions::band_damping)
      .def_readonly("band_height", &handoff::MujocoSimOptions::band_height)
      .def_readonly("band_level_stiffness", &handoff::MujocoSimOptions::band_level_stiffness)
      .def_readonly("band_level_damping", &handoff::MujocoSimOptions::band_level_damping);

  const handoff::MujocoSimOptions defaults;

  py::class_<EpisodeStepper>(m, "EpisodeStepper")
      .def(py::init([](handoff::Controller& controller, const handoff::RobotConfig& robot, const std::string& scene_xml,
                       double rate_hz, double band_stiffness, double band_damping, double band_height,
                       double band_level_stiffness, double band_level_damping,
                       const std::vector<std::string>& record_bodies, int command_period_ticks) {
             handoff::MujocoSimOptions o;
             o.scene_xml = scene_xml;
             o.control_rate_hz = rate_hz;
             o.physics_rate_hz = rate_hz;
             o.band_stiffness = band_stiffness;
             o.band_damping = band_damping;
             o.band_height = band_height;
             o.band_level_stiffness = band_level_stiffness;
             o.band_level_damping = band_level_damping;
             return new EpisodeStepper(&controller, robot, o, record_bodies, command_period_ticks);
           }),
           py::arg("controller"), py::arg("robot"), py::arg("scene_xml"), py::arg("rate_hz") = 500.0,
           py::arg("band_stiffness") = defaults.band_stiffness, py::arg("band_damping") = defaults.band_damping,
           py::arg("band_height") = defaults.band_height,
           py::arg("band_level_stiffness") = defaults.band_level_stiffness,
           py::arg("band_level_damping") = defaults.band_level_damping, py::arg("record_bodies"),
           py::arg("command_period_ticks"),
           py::keep_alive<1, 2>())  // the controller lives as long as the stepper
      .def("reset", &EpisodeStepper::reset)
      .def(
          "set_command", [](EpisodeStepper& s, const Arr& c) { s.set_command(command(c)); }, py::arg("command"))
      .def(
          "set_pre_policy_command", [](EpisodeStepper& s, const Arr& c) { s.set_pre_policy_command(command(c)); },
          py::arg("command"))
      .def("set_arm_indices", &EpisodeStepper::set_arm_indices, py::arg("indices"))
      .def(
          "set_arm_targets",
          [](EpisodeStepper& s, const Arr& q, size_t expected) {
            if (static_cast<size_t>(q.size()) != expected) throw std::invalid_argument("arm targets: wrong size");
            s.set_arm_targets(q.data());
          },
          py::arg("q"), py::arg("expected"))
      .def("clear_arm_targets", &EpisodeStepper::clear_arm_targets)
      .def(
          "advance",
          [](EpisodeStepper& s, int n, bool pause_at_policy, const py::object& record, const py::object& modes,
             const py::object& inputs) {
            double* r = rows<double>(record, n, EpisodeStepper::kRecordColumns, "record");
            int8_t* md = rows<int8_t>(modes, n, 1, "modes");
            double* in = rows<double>(inputs, n, s.sim().model()->nu + 6, "inputs");
            py::gil_scoped_release release;
            return s.advance(n, pause_at_policy, r, md, in);
          },
          py::arg("n"), py::arg("pause_at_policy") = false, py::arg("record") = py::none(),
          py::arg("modes") = py::none(), py::arg("inputs") = py::none(),
          "Advance up to n ticks in C++; fills record (n x 19), modes (n,), inputs (n x nu+6) row by row. "
          "Returns the ticks completed (fewer when paused at the POLICY-entry tick).")
      .def_property_readonly("tick", &EpisodeStepper::tick)
      .def_property_readonly("policy_start_tick",
                             [](const EpisodeStepper& s) -> py::object {
                               if (s.policy_start_tick() < 0) return py::none();
                               return py::int_(s.policy_start_tick());
                             })
      .def_property_readonly("pending", &EpisodeStepper::pending)
      .def_property_readonly("band", [](const EpisodeStepper& s) { return s.sim().band_enabled(); })
      .def(
          "set_gripper", [](EpisodeStepper& s, int hand, bool closed) { s.sim().set_gripper(hand, closed); },
          py::arg("hand"), py::arg("closed"), "Hand 0 left, 1 right: close arms the grasp constraint, open releases.")
      .def(
          "gripper_closed", [](const EpisodeStepper& s, int hand) { return s.sim().gripper_closed(hand); },
          py::arg("hand"))
      .def(
          "held", [](const EpisodeStepper& s, int hand) { return s.sim().held_name(hand); }, py::arg("hand"),
          "The body name the hand holds, '' when none.")
      .def_property_readonly("graspable",
                             [](const EpisodeStepper& s) {
                               std::vector<std::string> names;
                               for (int body : s.sim().graspable_bodies()) {
                                 names.emplace_back(mj_id2name(s.sim().model(), mjOBJ_BODY, body));
                               }
                               return names;
                             })
      .def(
          "push",
          [](EpisodeStepper& s, const std::array<double, 3>& force, double duration_s) {
            s.sim().push(force, duration_s);
          },
          py::arg("force"), py::arg("duration_s"), "External force on the root body (world, N), as the bridge's push.")
      .def_property_readonly("q",
                             [](const EpisodeStepper& s) {
                               const auto& sim = s.sim();
                               const mjModel* m = sim.model();
                               const mjData* d = const_cast<handoff::MujocoSim&>(sim).data();
                               py::array_t<double> out(sim.num_joints());
                               double* o = out.mutable_data();
                               for (int i = 0; i < sim.num_joints(); ++i) o[i] = d->qpos[m->jnt_qposadr[sim.joint_ids()[i]]];
                               return out;
                             })
      .def_property_readonly("qpos",
                             [](EpisodeStepper& s) {
                               return py::array_t<double>(s.sim().model()->nq, s.sim().data()->qpos);
                             })
      .def_property_readonly("xfrc_applied", [](EpisodeStepper& s) {
        const mjModel* m = s.sim().model();
        return py::array_t<double>({static_cast<py::ssize_t>(m->nbody), static_cast<py::ssize_t>(6)},
                                   s.sim().data()->xfrc_applied);
      });
}
