#pragma once
// Conversions between Python values and cdacn's, shared by both extension modules: errors
// become ValueError (a bad value: cdacn::Error) or RuntimeError (a call out of order), and
// seeds and arrays from Python are checked with messages that name what was wrong.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace cdacn::python {

namespace py = pybind11;

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// CallOrderError -> RuntimeError, cdacn::Error -> ValueError, with the CLI's message.
void register_errors();

// None, or an integer in [0, 2^64) (a bool is refused): Error naming `what` otherwise.
std::optional<std::uint64_t> seed_from(py::handle seed, const std::string& what = "seed");

// Python's spelling of a shape: "(1,)", "(4, 84, 84)".
std::string shape_text(const std::vector<py::ssize_t>& shape);

// An array-like of real numbers (floats or integers, not bools, strings or objects) with
// exactly `shape`, as C-ordered doubles (no copy when it already is one). Error naming `what`.
DoubleArray real_array(py::handle x, const std::vector<py::ssize_t>& shape,
                       const std::string& what);

}  // namespace cdacn::python
