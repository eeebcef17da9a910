// What the parts of the gonio Python module share: the Python-side wrappers of gonio's samples,
// fit results and materials, NumPy views and argument checks, JSON to Python conversion, and the
// C++ exceptions the module's translator turns into Python's (module.cpp).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "gonio/core/brdf.hpp"
#include "gonio/core/error.hpp"
#include "gonio/core/material.hpp"
#include "gonio/core/samples.hpp"
#include "gonio/fit/fit.hpp"
#include "gonio/fit/model_fit.hpp"

namespace gonio::python {

namespace py = pybind11;

// Installs the translation of gonio's C++ exceptions into the module's Python ones (module.cpp).
void register_exceptions(py::module_& m);

// A file gonio cannot read (malformed, truncated): gonio.FormatError, a ValueError.
class FormatFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// A file that does not exist: FileNotFoundError with the file name.
class MissingFile : public std::runtime_error {
 public:
  explicit MissingFile(const std::filesystem::path& path)
      : std::runtime_error(path.string() + ": no such file or directory"), path_(path.string()) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};
// A file that could not be written (a folder missing or not writable): OSError.
class WriteFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// A bad argument found by the module itself (wrong array dtype or shape, unknown choice).
class BadArgument : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// Throws MissingFile when `path` does not exist.
void require_existing(const std::filesystem::path& path);
// Runs `read` on an existing file: gonio's errors become FormatFailure (naming the file), a
// missing file MissingFile; file-system errors pass through (OSError).
template <class Read>
auto read_file(const std::filesystem::path& path, Read read) {
  require_existing(path);
  try {
    return read();
  } catch (const std::filesystem::filesystem_error&) {
    throw;
  } catch (const gonio::InvalidOption&) {
    throw;
  } catch (const gonio::Error& e) {
    throw FormatFailure(e.what());
  }
}

// Runs `write`, which writes files: gonio's errors other than bad options become WriteFailure.
template <class Write>
auto write_file(Write write) {
  try {
    return write();
  } catch (const gonio::InvalidOption&) {
    throw;
  } catch (const gonio::Error& e) {
    throw WriteFailure(e.what());
  }
}

// nlohmann::json as plain Python objects (dict, list, str, int, float, bool, None).
py::object json_to_python(const nlohmann::json& j);

// A read-only NumPy array over memory `base` keeps alive (no copy).
py::array read_only_view(const double* data, std::vector<py::ssize_t> shape,
                         std::vector<py::ssize_t> strides, py::handle base);
// Marks an array read-only.
void make_read_only(py::array& a);
// A float64 array argument of the given shape (-1: any length); throws BadArgument naming the
// argument and the shape it needs otherwise.
py::array_t<double> float64_argument(const py::handle& value, const char* name,
                                     std::vector<py::ssize_t> shape, const char* shape_text);

// gonio.Samples: a SampleSet shared with the arrays that view it.
struct Samples {
  std::shared_ptr<const SampleSet> set;
  std::vector<std::string> notes;  // what the reader changed or left out of the file
  // Angles in degrees, computed on first use (gonio stores radians).
  std::optional<py::array> degrees[4];
};

// gonio.Material: a material document (analytic models) and its Brdf.
struct Material {
  std::optional<MaterialDoc> doc;  // none for a tabulated (measured) material
  BrdfPtr brdf;
  std::string source;
};

// What gonio.FitResult shows of a fit by the Phong fitter or by the model family's fitter.
struct FitOutcome {
  std::vector<std::string> parameter_names;
  std::vector<double> stddev;
  std::vector<std::vector<double>> correlation;
  FitInfo info;
  MaterialDoc doc;
  nlohmann::json json;  // to_json(doc)
  BrdfPtr brdf;         // the model family's fitted model; null: core evaluates `doc`
};

// A Material from a Python argument: a Material, a FitResult or a path to a material file.
std::shared_ptr<const Material> material_argument(const py::handle& source, const char* name);
// A SampleSet from a Python argument: Samples or a path to a sample file.
std::shared_ptr<const SampleSet> samples_argument(const py::handle& source, const char* name);
// The samples of any file gonio reads (a session folder is packed).
std::shared_ptr<Samples> read_any(const std::filesystem::path& path);

void bind_samples(py::module_& m);
void bind_fit(py::module_& m);
void bind_material(py::module_& m);
void bind_output(py::module_& m);
void bind_acquisition(py::module_& m);

}  // namespace gonio::python
