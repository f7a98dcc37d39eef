// Shared argument checks for the bindings: numpy inputs of a required length, with an error
// that names the argument (bad input gets a clear error, never a silent misread).
#pragma once

#include <pybind11/numpy.h>

#include <array>
#include <stdexcept>
#include <string>

namespace handoff::bindings {

namespace py = pybind11;
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline const double* checked(const DoubleArray& a, py::ssize_t n, const char* what) {
  if (a.size() != n) {
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(n) + " values, got " +
                                std::to_string(a.size()));
  }
  return a.data();
}

template <size_t N>
std::array<double, N> fixed(const DoubleArray& a, const char* what) {
  const double* p = checked(a, N, what);
  std::array<double, N> out{};
  std::copy(p, p + N, out.begin());
  return out;
}

}  // namespace handoff::bindings
