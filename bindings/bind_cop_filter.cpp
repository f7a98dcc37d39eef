// Python bindings of the deploy-time CoP filter: evaluation and training call the exact
// filter the runtime runs.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <stdexcept>
#include <string>

#include "array_args.hpp"
#include "filter/cop_filter.hpp"

namespace py = pybind11;
using handoff::CopFilter;
using handoff::CopFilterConfig;
using handoff::CopFilterResult;
using handoff::CopGate;

namespace {
using Arr = handoff::bindings::DoubleArray;
using handoff::bindings::checked;
template <size_t N>
std::array<double, N> arr(const Arr& a, const char* what) { return handoff::bindings::fixed<N>(a, what); }
}  // namespace

void bind_cop_filter(py::module_& m) {
  py::enum_<CopGate>(m, "CopGate")
      .value("ACTIVE", CopGate::kActive)
      .value("DISABLED", CopGate::kDisabled)
      .value("FEET_NOT_LEVEL", CopGate::kFeetNotLevel)
      .value("MOVING", CopGate::kMoving)
      .value("TOO_HIGH", CopGate::kTooHigh);

  py::class_<CopFilterConfig>(m, "CopFilterConfig")
      .def(py::init<>())
      .def_readwrite("enabled", &CopFilterConfig::enabled)
      .def_readwrite("delta", &CopFilterConfig::delta)
      .def_readwrite("h_tgt", &CopFilterConfig::h_tgt)
      .def_readwrite("control_dt", &CopFilterConfig::control_dt)
      .def_readwrite("gravity", &CopFilterConfig::gravity)
      .def_readwrite("max_correction", &CopFilterConfig::max_correction)
      .def_readwrite("max_foot_tilt", &CopFilterConfig::max_foot_tilt)
      .def_readwrite("max_foot_dz", &CopFilterConfig::max_foot_dz)
      .def_readwrite("max_gyro", &CopFilterConfig::max_gyro)
      .def_readwrite("max_com_speed", &CopFilterConfig::max_com_speed)
      .def_readwrite("max_com_height", &CopFilterConfig::max_com_height);

  py::class_<CopFilterResult>(m, "CopFilterResult")
      .def_readonly("gate", &CopFilterResult::gate)
      .def_readonly("corrected", &CopFilterResult::corrected)
      .def_readonly("h", &CopFilterResult::h)
      .def_readonly("h_pred_raw", &CopFilterResult::h_pred_raw)
      .def_readonly("h_pred", &CopFilterResult::h_pred)
      .def_readonly("lookahead", &CopFilterResult::lookahead);

  py::class_<CopFilter>(m, "CopFilter")
      .def(py::init<>())
      .def("configure", &CopFilter::configure, py::arg("mjcf_path"), py::arg("joint_names"), py::arg("config"),
           py::arg("lower") = std::vector<double>{}, py::arg("upper") = std::vector<double>{},
           py::arg("payload") = std::vector<handoff::PayloadMass>{})
      .def_property(
          "config", [](CopFilter& f) { return f.config(); },
          [](CopFilter& f, const CopFilterConfig& c) { f.config() = c; })
      .def(
          "evaluate",
          [](CopFilter& f, const Arr& q, const Arr& quat) {
            f.evaluate(checked(q, CopFilter::kJoints, "q"), arr<4>(quat, "quat_wxyz"));
          },
          py::arg("q"), py::arg("quat_wxyz"))
      .def(
          "apply",
          [](CopFilter& f, const Arr& q, const Arr& dq, const Arr& quat, const Arr& gyro, const Arr& target) {
            Arr out(CopFilter::kJoints);
            double* o = out.mutable_data();
            const double* t = checked(target, CopFilter::kJoints, "q_target");
            std::copy(t, t + CopFilter::kJoints, o);
            const CopFilterResult r = f.apply(checked(q, CopFilter::kJoints, "q_meas"),
                                              checked(dq, CopFilter::kJoints, "dq_meas"), arr<4>(quat, "quat_wxyz"),
                                              arr<3>(gyro, "gyro"), o);
            return py::make_tuple(out, r);
          },
          py::arg("q_meas"), py::arg("dq_meas"), py::arg("quat_wxyz"), py::arg("gyro"), py::arg("q_target"),
          "Returns (filtered q_target, CopFilterResult).")
      .def(
          "apply_inplace_bench",
          [](CopFilter& f, const Arr& q, const Arr& dq, const Arr& quat, const Arr& gyro, Arr target, int n) {
            // Timing helper: n calls in C++ with no Python in the loop; returns ns per call.
            const auto qa = arr<4>(quat, "quat_wxyz");
            const auto ga = arr<3>(gyro, "gyro");
            double* t = target.mutable_data();
            std::vector<double> buf(t, t + CopFilter::kJoints);
            const auto t0 = std::chrono::steady_clock::now();
            for (int i = 0; i < n; ++i) {
              std::copy(t, t + CopFilter::kJoints, buf.begin());
              f.apply(q.data(), dq.data(), qa, ga, buf.data());
            }
            const auto t1 = std::chrono::steady_clock::now();
            return std::chrono::duration<double, std::nano>(t1 - t0).count() / n;
          },
          py::arg("q_meas"), py::arg("dq_meas"), py::arg("quat_wxyz"), py::arg("gyro"), py::arg("q_target"),
          py::arg("n") = 1000)
      .def_property_readonly("com", [](const CopFilter& f) { return Eigen::Vector3d(f.com()); })
      .def_property_readonly("com_jacobian_joints",
                             [](const CopFilter& f) { return Eigen::MatrixXd(f.com_jacobian_joints()); })
      .def_property_readonly("contact_consistent_jacobian",
                             [](const CopFilter& f) { return Eigen::MatrixXd(f.contact_consistent_jacobian()); })
      .def_property_readonly("h", &CopFilter::h)
      .def_property_readonly("grad_h", [](const CopFilter& f) { return Eigen::Vector2d(f.grad_h()); })
      .def_property_readonly("corners", [](const CopFilter& f) { return Eigen::MatrixXd(f.corners()); })
      .def_property_readonly("subspace", [](const CopFilter& f) { return f.subspace(); })
      .def_property_readonly("result", &CopFilter::result);
}
