// gonio.read and gonio.Samples: any sample file gonio reads, as NumPy arrays over gonio's own
// buffers. The SampleSet holds one column per quantity, in radians; the views of those columns
// (per-channel values and sigma, radian angles, and values of a one-channel set) copy nothing.
// Angles in degrees and the (n, channels) blocks of several channels are copied once, on first
// use, and kept.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <filesystem>

#include "common.hpp"
#include "gonio/acquisition/session.hpp"
#include "gonio/core/geometry.hpp"
#include "gonio/store/io.hpp"

namespace gonio::python {

namespace {

namespace fs = std::filesystem;

constexpr const char* kAngleNames[4] = {"theta_i", "phi_i", "theta_o", "phi_o"};

std::span<const double> angle_column(const SampleSet& s, int which) {
  switch (which) {
    case 0:
      return s.theta_i();
    case 1:
      return s.phi_i();
    case 2:
      return s.theta_o();
    default:
      return s.phi_o();
  }
}

Samples& unwrap(const py::object& self) {
  return self.cast<Samples&>();
}

py::ssize_t count(const SampleSet& s) {
  return static_cast<py::ssize_t>(s.size());
}

// Column `channel` of values (or sigma) as a view.
py::array channel_view(const py::object& self, std::size_t channel, bool sigma) {
  const SampleSet& s = *unwrap(self).set;
  if (channel >= s.channel_count())
    throw py::index_error("channel " + std::to_string(channel) + " out of range (the set has " +
                          std::to_string(s.channel_count()) + " channel(s))");
  const std::span<const double> column = sigma ? s.sigma(channel) : s.value(channel);
  return read_only_view(column.data(), {count(s)}, {sizeof(double)}, self);
}

// values or sigma as (n, channels): a view for one channel, else a copy kept in `cache`.
py::object block(const py::object& self, bool sigma) {
  Samples& w = unwrap(self);
  const SampleSet& s = *w.set;
  if (sigma && !s.has_sigma()) return py::none();
  const auto channels = static_cast<py::ssize_t>(s.channel_count());
  if (channels == 1) {
    const std::span<const double> column = sigma ? s.sigma(0) : s.value(0);
    return read_only_view(column.data(), {count(s), 1}, {sizeof(double), sizeof(double)}, self);
  }
  std::optional<py::array>& cache = sigma ? w.sigma_block : w.values_block;
  if (!cache) {
    // Column-major, so each channel is one contiguous copy of gonio's column.
    py::array_t<double, py::array::f_style> a({count(s), channels});
    double* out = a.mutable_data();
    for (py::ssize_t c = 0; c < channels; ++c) {
      const auto column =
          sigma ? s.sigma(static_cast<std::size_t>(c)) : s.value(static_cast<std::size_t>(c));
      std::copy(column.begin(), column.end(), out + c * count(s));
    }
    py::array view = a;
    make_read_only(view);
    cache = view;
  }
  return *cache;
}

py::array degrees(const py::object& self, int which) {
  Samples& w = unwrap(self);
  if (!w.degrees[which]) {
    const std::span<const double> column = angle_column(*w.set, which);
    py::array_t<double> a(static_cast<py::ssize_t>(column.size()));
    double* out = a.mutable_data();
    for (std::size_t i = 0; i < column.size(); ++i) out[i] = rad_to_deg(column[i]);
    py::array view = a;
    make_read_only(view);
    w.degrees[which] = view;
  }
  return *w.degrees[which];
}

// gonio.Samples(theta_i, phi_i, theta_o, phi_o, values, sigma=None, channels=None).
std::shared_ptr<Samples> make_samples(const py::object& theta_i, const py::object& phi_i,
                                      const py::object& theta_o, const py::object& phi_o,
                                      const py::object& values, const py::object& sigma,
                                      const py::object& channel_names) {
  if (!py::isinstance<py::array>(theta_i))
    float64_argument(theta_i, "theta_i", {-1}, "(n,)");  // names what it needs
  const py::ssize_t n = py::reinterpret_borrow<py::array>(theta_i).shape(0);
  const std::string n_text = "(" + std::to_string(n) + ",)";
  const py::array_t<double> angles[4] = {float64_argument(theta_i, "theta_i", {-1}, "(n,)"),
                                         float64_argument(phi_i, "phi_i", {n}, n_text.c_str()),
                                         float64_argument(theta_o, "theta_o", {n}, n_text.c_str()),
                                         float64_argument(phi_o, "phi_o", {n}, n_text.c_str())};
  const bool flat =
      py::isinstance<py::array>(values) && py::reinterpret_borrow<py::array>(values).ndim() == 1;
  const std::string block_text =
      "(" + std::to_string(n) + ", channels) or (" + std::to_string(n) + ",)";
  py::array_t<double> v = flat ? float64_argument(values, "values", {n}, block_text.c_str())
                               : float64_argument(values, "values", {n, -1}, block_text.c_str());
  const py::ssize_t channels = flat ? 1 : v.shape(1);
  if (channels < 1) throw BadArgument("values must have at least one channel (shape (n, 1))");
  const std::string same_text =
      flat ? n_text : "(" + std::to_string(n) + ", " + std::to_string(channels) + ")";
  std::optional<py::array_t<double>> sg;
  if (!sigma.is_none())
    sg = flat ? float64_argument(sigma, "sigma", {n}, same_text.c_str())
              : float64_argument(sigma, "sigma", {n, channels}, same_text.c_str());

  std::vector<Channel> names;
  if (channel_names.is_none()) {
    if (channels == 3) {
      names = rgb_channels();
    } else if (channels == 1) {
      names = {{"Y", std::nullopt}};
    } else {
      for (py::ssize_t c = 0; c < channels; ++c)
        names.push_back({"C" + std::to_string(c + 1), std::nullopt});
    }
  } else {
    const auto given = channel_names.cast<std::vector<std::string>>();
    if (static_cast<py::ssize_t>(given.size()) != channels)
      throw BadArgument("channels must name " + std::to_string(channels) + " channel(s), got " +
                        std::to_string(given.size()));
    const std::vector<Channel> rgb = rgb_channels();
    for (const auto& name : given) {
      Channel c{name, std::nullopt};
      for (const auto& known : rgb)
        if (known.name == name) c.wavelength_nm = known.wavelength_nm;
      names.push_back(c);
    }
  }

  auto set = std::make_shared<SampleSet>(names, sg.has_value());
  set->reserve(static_cast<std::size_t>(n));
  const auto ti = angles[0].unchecked<1>(), pi = angles[1].unchecked<1>(),
             to = angles[2].unchecked<1>(), po = angles[3].unchecked<1>();
  std::vector<double> row(static_cast<std::size_t>(channels)), row_sigma;
  if (sg) row_sigma.resize(static_cast<std::size_t>(channels));
  for (py::ssize_t i = 0; i < n; ++i) {
    for (py::ssize_t c = 0; c < channels; ++c) {
      const auto k = static_cast<std::size_t>(c);
      row[k] = flat ? v.at(i) : v.at(i, c);
      if (sg) row_sigma[k] = flat ? sg->at(i) : sg->at(i, c);
    }
    set->push_back({deg_to_rad(ti(i)), deg_to_rad(pi(i)), deg_to_rad(to(i)), deg_to_rad(po(i))},
                   row, row_sigma);
  }
  auto w = std::make_shared<Samples>();
  w->set = std::move(set);
  return w;
}

}  // namespace

std::shared_ptr<Samples> read_any(const fs::path& path) {
  auto w = std::make_shared<Samples>();
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    if (!fs::is_regular_file(path / "session.json", ec))
      throw FormatFailure(path.string() +
                          ": a folder that is not a gonio session (no session.json)");
    w->set = read_file(path, [&] { return std::make_shared<const SampleSet>(pack_session(path)); });
    return w;
  }
  w->set = read_file(
      path, [&] { return std::make_shared<const SampleSet>(read_samples(path, &w->notes)); });
  return w;
}

std::shared_ptr<const SampleSet> samples_argument(const py::handle& source, const char* name) {
  if (py::isinstance<Samples>(source)) return source.cast<Samples&>().set;
  if (py::isinstance<py::str>(source) || py::hasattr(source, "__fspath__")) {
    const auto path = source.cast<fs::path>();
    py::gil_scoped_release unlocked;
    return read_any(path)->set;
  }
  throw BadArgument(std::string(name) + " must be gonio.Samples or a path to a sample file, got " +
                    std::string(py::str(py::type::of(source))));
}

void bind_samples(py::module_& m) {
  py::class_<Samples, std::shared_ptr<Samples>> cls(m, "Samples", R"(BRDF samples: geometry and f_r.

Samples(theta_i, phi_i, theta_o, phi_o, values, sigma=None, channels=None) builds a set from
float64 arrays: the four angles in degrees, shape (n,); values (f_r in 1/sr) of shape
(n, channels) or (n,); sigma (1-sigma of the values) of the same shape; channels the channel
names (default R, G, B for three channels, Y for one).

The arrays a Samples gives are read-only. Those that view gonio's own buffers copy nothing:
channel_values(c), channel_sigma(c), theta_i_rad ... phi_o_rad, and values / sigma of a
one-channel set (their .base leads back to the Samples). gonio stores angles in radians and one
column per channel, so the degree angles and the (n, channels) values and sigma of several
channels are copied once, on first use, and kept.)");
  cls.def(py::init(&make_samples), py::arg("theta_i"), py::arg("phi_i"), py::arg("theta_o"),
          py::arg("phi_o"), py::arg("values"), py::arg("sigma") = py::none(),
          py::arg("channels") = py::none(),
          "Builds samples from float64 NumPy arrays (angles in degrees, f_r in 1/sr).");
  cls.def(
      "__len__", [](const Samples& s) { return s.set->size(); }, "The number of samples.");
  cls.def(
      "__repr__",
      [](const Samples& s) {
        return "<gonio.Samples: " + std::to_string(s.set->size()) + " samples, " +
               std::to_string(s.set->channel_count()) + " channel(s)" +
               (s.set->has_sigma() ? ", with sigma>" : ">");
      },
      "A short description.");
  cls.def_property_readonly(
      "channels",
      [](const Samples& s) {
        std::vector<std::string> names;
        for (const auto& c : s.set->channels()) names.push_back(c.name);
        return names;
      },
      "The channel names, e.g. ['R', 'G', 'B'].");
  cls.def_property_readonly(
      "wavelengths_nm",
      [](const Samples& s) {
        py::list out;
        for (const auto& c : s.set->channels())
          out.append(c.wavelength_nm ? py::object(py::float_(*c.wavelength_nm)) : py::none());
        return out;
      },
      "The channels' wavelengths in nm, None where unknown.");
  cls.def_property_readonly(
      "notes", [](const Samples& s) { return s.notes; },
      "What the reader changed or left out of the file (one sentence each).");
  for (int k = 0; k < 4; ++k) {
    const std::string name = kAngleNames[k];
    cls.def_property_readonly(
        name.c_str(), [k](const py::object& self) { return degrees(self, k); },
        (name + " in degrees, float64 of shape (n,) (a copy made once: gonio stores radians).")
            .c_str());
    cls.def_property_readonly(
        (name + "_rad").c_str(),
        [k](const py::object& self) {
          const SampleSet& s = *unwrap(self).set;
          return read_only_view(angle_column(s, k).data(), {count(s)}, {sizeof(double)}, self);
        },
        (name + " in radians, a read-only view of gonio's column, shape (n,).").c_str());
  }
  cls.def_property_readonly(
      "values", [](const py::object& self) { return block(self, false); },
      "f_r in 1/sr, float64 of shape (n, channels), read-only.");
  cls.def_property_readonly(
      "sigma", [](const py::object& self) { return block(self, true); },
      "1-sigma of the values, shape (n, channels), or None when the set has none.");
  cls.def(
      "channel_values",
      [](const py::object& self, std::size_t c) { return channel_view(self, c, false); },
      py::arg("channel"), "f_r of one channel, a read-only view of gonio's column, shape (n,).");
  cls.def(
      "channel_sigma",
      [](const py::object& self, std::size_t c) -> py::object {
        if (!unwrap(self).set->has_sigma()) return py::none();
        return channel_view(self, c, true);
      },
      py::arg("channel"), "1-sigma of one channel as a view (shape (n,)), or None.");
  cls.def(
      "save",
      [](const Samples& s, const fs::path& path, std::optional<double> precision) {
        if (precision && !(*precision >= 1e-7 && *precision <= 0.5))
          throw BadArgument("precision must be in [1e-7, 0.5]");
        const SampleFormatInfo* format = format_for_extension(lower_extension(path));
        if (!format || !format->write)
          throw BadArgument("path " + path.string() + ": cannot write that kind of file (use " +
                            writable_extensions() + ")");
        std::vector<std::string> notes;
        {
          py::gil_scoped_release unlocked;
          WriteOptions opts;
          opts.notes = &notes;
          opts.precision = precision;
          write_file([&] { write_samples(path, *s.set, opts); });
        }
        return notes;
      },
      py::arg("path"), py::arg("precision") = py::none(),
      "Writes the samples in the format of the path's extension (.exr store, .binary MERL, .csv), "
      "as gonio convert does; precision: the store's maximum relative error where the data has "
      "no sigma, in [1e-7, 0.5] (default 1e-4). Returns what the writer changed (notes).");

  m.def(
      "read",
      [](const fs::path& path) {
        py::gil_scoped_release unlocked;
        return read_any(path);
      },
      py::arg("path"),
      "Reads any file gonio reads (store .exr, MERL .binary, ALTA, CSV, a session folder) as "
      "Samples; tabulated files give their valid cells. Raises FileNotFoundError, OSError or "
      "gonio.FormatError.");
}

}  // namespace gonio::python
