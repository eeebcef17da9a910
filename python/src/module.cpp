// The gonio Python module (gonio._gonio, re-exported by the gonio package): its exceptions, the
// translation of gonio's C++ errors into them, and the helpers the bindings share.
#include <pybind11/stl.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "common.hpp"
#include "gonio/core/error.hpp"
#include "gonio/drivers/devices.hpp"

namespace gonio::python {

void require_existing(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw MissingFile(path);
}

py::object json_to_python(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::null:
      return py::none();
    case nlohmann::json::value_t::boolean:
      return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer:
      return py::int_(j.get<std::int64_t>());
    case nlohmann::json::value_t::number_unsigned:
      return py::int_(j.get<std::uint64_t>());
    case nlohmann::json::value_t::number_float:
      return py::float_(j.get<double>());
    case nlohmann::json::value_t::string:
      return py::str(j.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list list;
      for (const auto& item : j) list.append(json_to_python(item));
      return list;
    }
    case nlohmann::json::value_t::object: {
      py::dict dict;
      for (const auto& [key, item] : j.items()) dict[py::str(key)] = json_to_python(item);
      return dict;
    }
    default:
      return py::none();
  }
}

void make_read_only(py::array& a) {
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
}

py::array read_only_view(const double* data, std::vector<py::ssize_t> shape,
                         std::vector<py::ssize_t> strides, py::handle base) {
  py::array a(py::dtype::of<double>(), std::move(shape), std::move(strides), data, base);
  make_read_only(a);
  return a;
}

py::array_t<double> float64_argument(const py::handle& value, const char* name,
                                     std::vector<py::ssize_t> shape, const char* shape_text) {
  const auto refuse = [&](const std::string& why) {
    throw BadArgument(std::string(name) + " must be a float64 NumPy array of shape " + shape_text +
                      ", got " + why);
  };
  if (!py::isinstance<py::array>(value)) refuse(std::string(py::str(py::type::of(value))));
  const auto a = py::reinterpret_borrow<py::array>(value);
  std::string got = "dtype " + std::string(py::str(a.dtype())) + " and shape (";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) got += (d ? ", " : "") + std::to_string(a.shape(d));
  got += a.ndim() == 1 ? ",)" : ")";
  if (!a.dtype().is(py::dtype::of<double>())) refuse(got);
  if (a.ndim() != static_cast<py::ssize_t>(shape.size())) refuse(got);
  for (std::size_t d = 0; d < shape.size(); ++d)
    if (shape[d] >= 0 && a.shape(static_cast<py::ssize_t>(d)) != shape[d]) refuse(got);
  return py::reinterpret_borrow<py::array_t<double>>(value);
}

namespace {

// Raises `type(errno, message, filename)` (the OSError family's constructor).
void raise_os_error(PyObject* type, int code, const std::string& message,
                    const std::string& filename) {
  py::object error = py::reinterpret_borrow<py::object>(type)(code, message, filename);
  PyErr_SetObject(type, error.ptr());
}

}  // namespace

void register_exceptions(py::module_& m) {
  // gonio.Error: gonio's own failures that are none of the kinds below.
  static py::exception<gonio::Error> error(m, "Error", PyExc_RuntimeError);
  error.doc() = "A failure gonio reports that is not a bad argument, file or device problem.";
  static py::exception<FormatFailure> format_error(m, "FormatError", PyExc_ValueError);
  format_error.doc() = "A file gonio cannot read (malformed, truncated); names the file and why.";
  static py::exception<DeviceError> device_error(m, "DeviceError", PyExc_RuntimeError);
  device_error.doc() = "A device failure (timeout, disconnect, over range...); names the device.";

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const FormatFailure& e) {
      PyErr_SetString(format_error.ptr(), e.what());
    } catch (const MissingFile& e) {
      raise_os_error(PyExc_FileNotFoundError, ENOENT, std::strerror(ENOENT), e.path());
    } catch (const WriteFailure& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const BadArgument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const gonio::InvalidOption& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const DeviceError& e) {
      PyErr_SetString(device_error.ptr(), e.what());
    } catch (const std::filesystem::filesystem_error& e) {
      const int code = e.code().value();
      PyObject* type = e.code() == std::errc::no_such_file_or_directory ? PyExc_FileNotFoundError
                                                                        : PyExc_OSError;
      raise_os_error(type, code, e.what(), e.path1().string());
    } catch (const gonio::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });
}

}  // namespace gonio::python

PYBIND11_MODULE(_gonio, m) {
  using namespace gonio::python;
  m.doc() =
      "gonio: measure, store, fit and export BRDFs. The compiled part of the gonio package; "
      "import gonio instead.";
  m.attr("__version__") = GONIO_VERSION;
  register_exceptions(m);
  bind_samples(m);
  bind_material(m);
  bind_fit(m);
  bind_output(m);
  bind_acquisition(m);
}
