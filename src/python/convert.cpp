#include "python/convert.hpp"

#include "core/error.hpp"
#include "python/native_env.hpp"

namespace cdacn::python {

void register_errors() {
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const CallOrderError& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    } catch (const Error& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
}

std::optional<std::uint64_t> seed_from(py::handle seed, const std::string& what) {
  if (seed.is_none()) return std::nullopt;
  const std::string bad = what + " must be None or an integer in [0, 2**64)";
  if (PyBool_Check(seed.ptr()) || !PyIndex_Check(seed.ptr()))
    throw Error(bad + " (got " + std::string(py::str(py::type::of(seed).attr("__name__"))) + ")");
  const py::int_ value = py::reinterpret_steal<py::int_>(PyNumber_Index(seed.ptr()));
  if (!value) {  // has __index__ but refuses: a numpy array of more than one element, say
    PyErr_Clear();
    throw Error(bad + " (got " + std::string(py::str(py::type::of(seed).attr("__name__"))) + ")");
  }
  const unsigned long long v = PyLong_AsUnsignedLongLong(value.ptr());
  if (PyErr_Occurred()) {  // negative or too large
    PyErr_Clear();
    throw Error(bad + " (got " + py::repr(value).cast<std::string>() + ")");
  }
  return static_cast<std::uint64_t>(v);
}

std::string shape_text(const std::vector<py::ssize_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + (shape.size() == 1 ? ",)" : ")");
}

DoubleArray real_array(py::handle x, const std::vector<py::ssize_t>& shape,
                       const std::string& what) {
  py::array a = py::array::ensure(x);
  if (!a) {
    PyErr_Clear();
    throw Error(what + " is not an array of numbers (got " +
                std::string(py::str(py::type::of(x).attr("__name__"))) + ")");
  }
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw Error(what + " has dtype " + std::string(py::str(a.dtype())) +
                ", expected real numbers (a float or integer dtype)");
  const std::vector<py::ssize_t> got(a.shape(), a.shape() + a.ndim());
  if (got != shape)
    throw Error(what + " has shape " + shape_text(got) + ", expected " + shape_text(shape));
  return DoubleArray::ensure(a);
}

}  // namespace cdacn::python
