// The Python module `basrelief._basrelief`: numpy arrays to the library's plain data and back,
// keyword options to ReliefOptions, the library's exceptions to Python ones. Like app/main.cpp it
// is a front end: no algorithm lives here, only conversions and the rules of the Python side (the
// GIL, keyword names, None for "off").

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "basrelief/export.h"
#include "basrelief/io.h"
#include "basrelief/pipeline.h"
#include "basrelief/render.h"
#include "basrelief/report.h"

namespace py = pybind11;
namespace br = basrelief;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// ---------------------------------------------------------------------------------------------
// Exceptions

// The Python classes, created once at import and kept by the module.
struct ExceptionTypes {
  py::handle error, invalid, io, solver;
};
ExceptionTypes exception_types;

py::handle new_exception(py::module_& m, const char* name, py::tuple bases, const char* doc,
                         py::dict attributes = {}) {
  const std::string qualified = std::string("basrelief.") + name;
  PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc, bases.ptr(), attributes.ptr());
  if (!type) throw py::error_already_set();
  m.add_object(name, type);  // the module holds a reference; ours is never released
  return type;
}

void raise_invalid_input(const char* message, const std::string& parameter) {
  py::object error = py::reinterpret_borrow<py::object>(exception_types.invalid)(message);
  error.attr("parameter") = parameter.empty() ? py::object(py::none()) : py::str(parameter);
  PyErr_SetObject(exception_types.invalid.ptr(), error.ptr());
}

void translate_exception(std::exception_ptr thrown) {
  try {
    if (thrown) std::rethrow_exception(thrown);
  } catch (const br::InvalidInputError& e) {
    raise_invalid_input(e.what(), e.parameter());
  } catch (const br::IOError& e) {
    PyErr_SetString(exception_types.io.ptr(), e.what());
  } catch (const br::SolverError& e) {
    PyErr_SetString(exception_types.solver.ptr(), e.what());
  } catch (const br::Error& e) {
    PyErr_SetString(exception_types.error.ptr(), e.what());
  }
}

// Errors of the Python side that are about a value: the same type as the library's, with the
// parameter named as the library names it.
[[noreturn]] void invalid(const std::string& message, const std::string& parameter) {
  throw br::InvalidInputError(message, parameter);
}

// ---------------------------------------------------------------------------------------------
// Progress and interruption

// Unwinds the library when Python code run from a progress callback raised (or Ctrl-C came).
struct PythonRaised {};

// The library's progress callback, calling a Python callable with the GIL held. The library is
// run with the GIL released; every call here also checks for Ctrl-C, so a long run can be
// interrupted even without a callback. Between a stage's start (0) and end (1), calls reach
// Python at most every kInterval: CG reports every iteration, and taking the GIL that often
// would slow a program whose other threads hold it.
class ProgressBridge {
 public:
  static constexpr std::chrono::milliseconds kInterval{20};

  void set_callback(py::object callback) { callback_ = std::move(callback); }

  // A std::function that holds only a pointer: the library copies it freely without the GIL.
  br::ProgressCallback function() {
    return [this](const std::string& stage, double fraction) { call(stage, fraction); };
  }

  // After the library unwound with PythonRaised, with the GIL held: raise the saved error.
  [[noreturn]] void raise_saved() {
    std::optional<py::error_already_set> error = std::move(error_);
    error_.reset();
    if (error) throw *error;
    throw std::runtime_error("a progress callback failed");
  }

 private:
  void call(const std::string& stage, double fraction) {
    const auto now = Clock::now();
    if (fraction > 0 && fraction < 1 && now - last_ < kInterval) return;
    last_ = now;
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) {
      error_.emplace();  // fetches the pending KeyboardInterrupt
      throw PythonRaised{};
    }
    if (callback_.is_none()) return;
    try {
      callback_(stage, fraction);
    } catch (py::error_already_set& e) {
      error_.emplace(std::move(e));
      throw PythonRaised{};
    }
  }

  py::object callback_ = py::none();
  std::optional<py::error_already_set> error_;
  Clock::time_point last_{};
};

// Runs `work` (library code only) with the GIL released; re-raises what a callback raised.
template <class Work>
auto without_gil(ProgressBridge* bridge, Work&& work) {
  try {
    py::gil_scoped_release released;
    return work();
  } catch (const PythonRaised&) {
    if (bridge) bridge->raise_saved();
    throw;
  }
}

// ---------------------------------------------------------------------------------------------
// Options

// Everything a relief call is told besides the image, as the Python side names it.
struct ReliefCall {
  br::ReliefOptions options;
  br::NormalY normal_y = br::NormalY::Up;
  br::Background background;  // with mask=None: how the background is found
  std::string encoding = "auto";
  std::size_t max_pixels = std::size_t{1} << 24;
  bool level_list = false;  // k was given as a list: the result is a list
  py::object progress = py::none();
  br::DepthLoadOptions depth;  // depth_relief(): invert, depth_scale
};

std::string type_name(const py::handle& value) {
  return py::str(py::type::handle_of(value).attr("__name__"));
}

template <class T>
T cast_arg(const std::string& name, const py::handle& value, const char* what) {
  try {
    return value.cast<T>();
  } catch (const py::cast_error&) {
    throw py::type_error(name + " must be " + what + ", not " + type_name(value));
  }
}

double number(const std::string& name, const py::handle& value) {
  if (py::isinstance<py::bool_>(value)) throw py::type_error(name + " must be a number, not bool");
  return cast_arg<double>(name, value, "a number");
}

long long integer(const std::string& name, const py::handle& value) {
  if (py::isinstance<py::bool_>(value))
    throw py::type_error(name + " must be an integer, not bool");
  return cast_arg<long long>(name, value, "an integer");
}

bool flag(const std::string& name, const py::handle& value) {
  return cast_arg<bool>(name, value, "True or False");
}

std::string text(const std::string& name, const py::handle& value) {
  return cast_arg<std::string>(name, value, "a string");
}

// A value that is None when off and must otherwise be > 0 (the library takes 0 for off).
double positive_or_none(const std::string& name, const py::handle& value,
                        const std::string& parameter) {
  if (value.is_none()) return 0;
  const double v = number(name, value);
  if (!(v > 0) || !std::isfinite(v)) invalid(name + " must be a number > 0 or None", parameter);
  return v;
}

template <class Enum>
Enum choice(const std::string& name, const py::handle& value,
            std::initializer_list<std::pair<const char*, Enum>> choices,
            const std::string& parameter) {
  const std::string s = text(name, value);
  std::string names;
  for (const auto& [key, e] : choices) {
    if (s == key) return e;
    names += std::string(names.empty() ? "'" : ", '") + key + "'";
  }
  invalid(name + " must be one of " + names + ", not '" + s + "'", parameter);
}

br::NormalY normal_y_of(const py::handle& value) {
  return choice<br::NormalY>(
      "normal_y", value,
      {{"up", br::NormalY::Up}, {"down", br::NormalY::Down}, {"auto", br::NormalY::Auto}},
      "normal_y");
}

// One density level from a number, a fraction ("5/9" or fractions.Fraction) or a string.
br::DensityLevel density_level(const py::handle& value) {
  if (py::isinstance<py::str>(value)) return br::parse_density_level(value.cast<std::string>());
  if (py::isinstance<py::bool_>(value) ||
      !py::isinstance(value, py::module_::import("numbers").attr("Real")))
    throw py::type_error("k must be a number, a string such as '5/9', or a list of them, not " +
                         type_name(value));
  // str() keeps a Fraction as "5/9" and a float exactly (shortest round-trip form).
  return br::parse_density_level(py::str(value));
}

// Applies keyword options to `call`, leaving the others as they are. `function` names the
// caller in the TypeError for an unknown keyword, as Python does.
void apply_options(ReliefCall& call, const py::dict& kwargs, const std::string& function) {
  br::ReliefOptions& o = call.options;
  for (const auto& [key, value] : kwargs) {
    const std::string name = py::str(key);
    if (name == "mode") {
      o.mesh = choice<br::MeshMode>(name, value,
                                    {{"adaptive", br::MeshMode::Adaptive},
                                     {"full", br::MeshMode::Full},
                                     {"error", br::MeshMode::Error}},
                                    "mesh");
    } else if (name == "k") {
      o.levels.clear();
      call.level_list = !py::isinstance<py::str>(value) && py::isinstance<py::sequence>(value);
      if (call.level_list) {
        for (const py::handle item : value) o.levels.push_back(density_level(item));
        if (o.levels.empty()) invalid("k must not be an empty list", "levels");
      } else {
        o.levels.push_back(density_level(value));
      }
    } else if (name == "method") {
      o.method = choice<br::Method>(name, value,
                                    {{"paper", br::Method::Paper},
                                     {"direct", br::Method::Direct},
                                     {"weyrich2007", br::Method::Weyrich2007},
                                     {"sun2009", br::Method::Sun2009},
                                     {"ji2014", br::Method::Ji2014}},
                                    "method");
    } else if ((name == "invert" || name == "depth_scale" || name == "blur" || name == "gamma") &&
               function != "depth_relief") {
      throw py::type_error(function + "() got an unexpected keyword argument '" + name +
                           "' (an option of depth_relief())");
    } else if (name == "invert") {
      call.depth.invert = flag(name, value);
    } else if (name == "depth_scale") {
      call.depth.depth_scale = positive_or_none(name, value, "depth_scale");
    } else if (name == "blur") {
      o.depth_filter.blur_sigma = value.is_none() ? 0.0 : number(name, value);
    } else if (name == "gamma") {
      o.depth_filter.gamma = number(name, value);
    } else if (name == "beta") {
      o.params.beta = number(name, value);
    } else if (name == "delta") {
      o.params.delta = number(name, value);
    } else if (name == "energy") {
      o.params.energy = choice<br::Energy>(
          name, value, {{"gradient", br::Energy::Gradient}, {"paper", br::Energy::Paper}},
          "energy");
    } else if (name == "facet_target") {
      o.params.facet_target = choice<br::FacetTarget>(
          name, value,
          {{"pixels", br::FacetTarget::Pixels}, {"vertices", br::FacetTarget::Vertices}},
          "facet_target");
    } else if (name == "max_slope") {
      o.params.max_slope = number(name, value);
    } else if (name == "solver") {
      o.params.solver = choice<br::SolverKind>(name, value,
                                               {{"auto", br::SolverKind::Auto},
                                                {"mg", br::SolverKind::Multigrid},
                                                {"dct", br::SolverKind::Dct},
                                                {"direct", br::SolverKind::Direct}},
                                               "solver");
    } else if (name == "tolerance") {
      o.params.tolerance = number(name, value);
      if (!(o.params.tolerance > 0) || !(o.params.tolerance < 1))
        invalid("tolerance must be in (0, 1)", "tolerance");
    } else if (name == "max_iterations") {
      const long long n = integer(name, value);
      if (n < 1 || n > 100000000) invalid("max_iterations must be in [1, 1e8]", "max_iterations");
      o.params.max_iterations = static_cast<int>(n);
    } else if (name == "cutout") {
      o.cutout = flag(name, value);
    } else if (name == "diagonal") {
      o.diagonal = choice<br::GridDiagonal>(
          name, value,
          {{"rising", br::GridDiagonal::Rising}, {"falling", br::GridDiagonal::Falling}},
          "diagonal");
    } else if (name == "triangulation") {
      o.triangulation =
          choice<br::ErrorMeshTriangulation>(name, value,
                                             {{"data", br::ErrorMeshTriangulation::DataDependent},
                                              {"delaunay", br::ErrorMeshTriangulation::Delaunay}},
                                             "triangulation");
    } else if (name == "triangles") {
      o.triangles = 0;
      if (!value.is_none()) {
        const long long t = integer(name, value);
        if (t < 2) invalid("a mesh needs at least 2 triangles", "triangles");
        o.triangles = static_cast<std::size_t>(t);
      }
    } else if (name == "max_error") {
      o.max_error = positive_or_none(name, value, "max_error");
    } else if (name == "max_error_percent") {
      o.max_error_fraction = positive_or_none(name, value, "max_error") / 100.0;
    } else if (name == "density_scale") {
      o.density_scale = number(name, value);
    } else if (name == "seed") {
      const long long seed = integer(name, value);
      if (seed < 0) invalid("seed must be an integer >= 0", "seed");
      o.seed = static_cast<std::uint64_t>(seed);
    } else if (name == "cvt_iterations") {
      const long long n = integer(name, value);
      if (n < 0 || n > 1000000) invalid("cvt_iterations must be in [0, 1e6]", "cvt_iterations");
      o.cvt_iterations = static_cast<int>(n);
    } else if (name == "canny_low" || name == "canny_high") {
      const double v = value.is_none() ? -1.0 : number(name, value);
      (name == "canny_low" ? o.features.canny_low : o.features.canny_high) = v;
    } else if (name == "width_mm") {
      o.scale.width_mm = positive_or_none(name, value, "scale.width_mm");
    } else if (name == "height") {
      o.scale.height = positive_or_none(name, value, "scale.height");
    } else if (name == "solid") {
      o.solid = flag(name, value);
    } else if (name == "base") {
      o.base = positive_or_none(name, value, "base");
    } else if (name == "compare_full") {
      o.compare_with_full = flag(name, value);
    } else if (name == "appearance") {
      o.measure_appearance = flag(name, value);
    } else if (name == "normal_y") {
      call.normal_y = normal_y_of(value);
    } else if (name == "origin") {
      o.origin = choice<br::Origin>("origin", value,
                                    {{"image", br::Origin::Image},
                                     {"bottom", br::Origin::Bottom},
                                     {"top", br::Origin::Top},
                                     {"center", br::Origin::Center}},
                                    "origin");
    } else if (name == "background") {
      call.background = br::parse_background(text(name, value));
    } else if (name == "encoding") {
      call.encoding = text(name, value);
      if (call.encoding != "auto" && call.encoding != "unit" && call.encoding != "components")
        invalid("encoding must be 'auto', 'unit' or 'components', not '" + call.encoding + "'",
                "encoding");
    } else if (name == "max_pixels") {
      const long long n = integer(name, value);
      if (n <= 0) invalid("max_pixels must be > 0", "max_pixels");
      call.max_pixels = static_cast<std::size_t>(n);
    } else if (name == "progress") {
      if (!value.is_none() && !PyCallable_Check(value.ptr()))
        throw py::type_error("progress must be a callable (stage, fraction) or None, not " +
                             type_name(value));
      call.progress = py::reinterpret_borrow<py::object>(value);
    } else {
      throw py::type_error(function + "() got an unexpected keyword argument '" + name + "'");
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Arrays

template <class Matrix>
py::array rows_array(const Matrix& m) {
  using T = typename Matrix::Scalar;
  static_assert(Matrix::IsRowMajor || Matrix::ColsAtCompileTime == 1);
  const auto rows = static_cast<py::ssize_t>(m.rows());
  py::array_t<T> out =
      Matrix::ColsAtCompileTime == 1
          ? py::array_t<T>({rows})
          : py::array_t<T>({rows, static_cast<py::ssize_t>(Matrix::ColsAtCompileTime)});
  if (m.size()) std::memcpy(out.mutable_data(), m.data(), sizeof(T) * m.size());
  return out;
}

py::array_t<float> normals_array(const br::NormalImage& image) {
  py::array_t<float> out({image.height, image.width, 3});
  float* p = out.mutable_data();
  for (const Eigen::Vector3f& n : image.normals) {
    *p++ = n.x();
    *p++ = n.y();
    *p++ = n.z();
  }
  return out;
}

template <class T>
py::array_t<T> image_array(const std::vector<T>& values, int width, int height) {
  py::array_t<T> out({height, width});
  if (!values.empty()) std::memcpy(out.mutable_data(), values.data(), sizeof(T) * values.size());
  return out;
}

py::array_t<bool> mask_array(const std::vector<std::uint8_t>& mask, int width, int height) {
  py::array_t<bool> out({height, width});
  bool* p = out.mutable_data();
  for (std::uint8_t v : mask) *p++ = v != 0;
  return out;
}

// An (H, W) mask: bool or uint8, nonzero = object; of the image's size when that is known
// (width > 0), else the library compares the sizes.
std::vector<std::uint8_t> mask_pixels(const py::handle& mask, int width = 0, int height = 0) {
  py::array a = py::array::ensure(mask);
  if (!a || a.ndim() != 2 || (width > 0 && (a.shape(0) != height || a.shape(1) != width)))
    invalid(width > 0 ? "mask must be an array of shape (" + std::to_string(height) + ", " +
                            std::to_string(width) + "), the image's height and width"
                      : std::string("mask must be an (H, W) array"),
            "mask");
  std::vector<std::uint8_t> out(static_cast<std::size_t>(a.size()));
  if (py::isinstance<py::array_t<bool>>(a)) {
    auto m = py::array_t<bool, py::array::c_style>::ensure(a);
    std::transform(m.data(), m.data() + out.size(), out.begin(),
                   [](bool v) { return std::uint8_t{v}; });
  } else if (py::isinstance<py::array_t<std::uint8_t>>(a)) {
    auto m = py::array_t<std::uint8_t, py::array::c_style>::ensure(a);
    std::transform(m.data(), m.data() + out.size(), out.begin(),
                   [](std::uint8_t v) { return std::uint8_t{v != 0}; });
  } else {
    invalid("mask must be a bool or uint8 array, not " + std::string(py::str(a.dtype())), "mask");
  }
  return out;
}

// The library's sample type of an array, or nothing.
std::optional<br::SampleType> sample_type(const py::array& a) {
  if (py::isinstance<py::array_t<std::uint8_t>>(a)) return br::SampleType::UInt8;
  if (py::isinstance<py::array_t<std::uint16_t>>(a)) return br::SampleType::UInt16;
  if (py::isinstance<py::array_t<float>>(a)) return br::SampleType::Float32;
  if (py::isinstance<py::array_t<double>>(a)) return br::SampleType::Float64;
  return std::nullopt;
}

br::FloatEncoding float_encoding(const std::string& encoding) {
  if (encoding == "unit") return br::FloatEncoding::Unit;
  if (encoding == "components") return br::FloatEncoding::Components;
  return br::FloatEncoding::Auto;
}

// An (H, W, 3) or (H, W, 4) array of normals as the library's image, decoded as files are
// (normal_image_from_samples: the same encodings, background rule, repairs and y decision).
br::NormalImage image_from_array(const py::handle& normals, const py::handle& mask,
                                 const ReliefCall& call, br::LoadReport& report) {
  py::array a = py::array::ensure(normals);
  if (!a) invalid("normals must be an array of shape (H, W, 3) or (H, W, 4)", "normals");
  if (a.ndim() != 3 || (a.shape(2) != 3 && a.shape(2) != 4))
    invalid("normals must be an array of shape (H, W, 3) or (H, W, 4), not " +
                std::string(py::str(a.attr("shape"))),
            "normals");
  const std::optional<br::SampleType> type = sample_type(a);
  if (!type)
    invalid("normals must be a uint8, uint16, float32 or float64 array, not " +
                std::string(py::str(a.dtype())),
            "normals");
  const bool is_float = *type == br::SampleType::Float32 || *type == br::SampleType::Float64;
  if (!is_float && call.encoding == "components")
    invalid("encoding 'components' needs a float array; integer arrays hold channel values",
            "encoding");
  if (a.shape(0) > (1 << 24) || a.shape(1) > (1 << 24))
    invalid("the image has more than 2^24 rows or columns", "max_pixels");
  a = py::array::ensure(a, py::array::c_style);  // a copy only when not C-ordered
  br::PixelSamples samples;
  samples.data = a.data();
  samples.size_bytes = static_cast<std::size_t>(a.nbytes());
  samples.height = static_cast<int>(a.shape(0));
  samples.width = static_cast<int>(a.shape(1));
  samples.channels = static_cast<int>(a.shape(2));
  samples.type = *type;
  samples.float_encoding = float_encoding(call.encoding);
  br::LoadOptions load;
  load.normal_y = call.normal_y;
  load.background = call.background;
  load.max_pixels = call.max_pixels;
  if (!mask.is_none()) load.mask_pixels = mask_pixels(mask, samples.width, samples.height);
  return br::normal_image_from_samples(samples, load, &report);
}

// An (H, W) or (H, W, 2) (grey + alpha) array of depths as the library's depth image, decoded
// as files are (depth_image_from_samples: the same background rule, invert and depth scale).
br::DepthImage depth_from_array(const py::handle& depth, const py::handle& mask,
                                const ReliefCall& call, br::DepthLoadReport& report) {
  py::array a = py::array::ensure(depth);
  if (!a || !(a.ndim() == 2 || (a.ndim() == 3 && a.shape(2) == 2)))
    invalid("depth must be an array of shape (H, W) or (H, W, 2) (with alpha)", "depth");
  const std::optional<br::SampleType> type = sample_type(a);
  if (!type)
    invalid("depth must be a uint8, uint16, float32 or float64 array, not " +
                std::string(py::str(a.dtype())),
            "depth");
  if (a.shape(0) > (1 << 24) || a.shape(1) > (1 << 24))
    invalid("the image has more than 2^24 rows or columns", "max_pixels");
  a = py::array::ensure(a, py::array::c_style);
  br::PixelSamples samples;
  samples.data = a.data();
  samples.size_bytes = static_cast<std::size_t>(a.nbytes());
  samples.height = static_cast<int>(a.shape(0));
  samples.width = static_cast<int>(a.shape(1));
  samples.channels = a.ndim() == 3 ? 2 : 1;
  samples.type = *type;
  br::DepthLoadOptions load = call.depth;
  load.background = call.background;
  load.max_pixels = call.max_pixels;
  if (!mask.is_none()) load.mask_pixels = mask_pixels(mask, samples.width, samples.height);
  return br::depth_image_from_samples(samples, load, &report);
}

// ---------------------------------------------------------------------------------------------
// Results

// One relief, as Python sees it.
struct Relief {
  std::string name;
  double k = 0;
  std::string mode;
  std::string units;
  double xy_scale = 1, z_scale = 1;
  int image_width = 0, image_height = 0;
  py::array vertices, triangles, heights, planar_vertices, planar_triangles;
  py::dict report;
};

Relief relief_of(const br::ReliefResult& result, std::size_t index,
                 const br::ReliefOptions& options, const br::ReportContext& context) {
  const br::ReliefLevel& level = result.levels[index];
  Relief r;
  r.name = level.name;
  r.k = level.k;
  r.mode = br::mesh_mode_name(result.mesh);
  r.units = level.units;
  r.xy_scale = level.xy_scale;
  r.z_scale = level.z_scale;
  r.image_width = result.width;
  r.image_height = result.height;
  r.vertices = rows_array(level.relief.vertices);
  r.triangles = rows_array(level.relief.triangles);
  r.heights = rows_array(level.heights);
  r.planar_vertices = rows_array(level.planar.vertices);
  r.planar_triangles = rows_array(level.planar.triangles);
  r.report = py::module_::import("json").attr("loads")(
      br::relief_report_json(result, index, options, context));
  return r;
}

// A Relief, or a list of them (one per level) when k was given as a list.
py::object reliefs_of(const br::ReliefResult& result, const ReliefCall& call,
                      const br::ReportContext& context) {
  if (!call.level_list) return py::cast(relief_of(result, 0, call.options, context));
  py::list levels;
  for (std::size_t i = 0; i < result.levels.size(); ++i)
    levels.append(py::cast(relief_of(result, i, call.options, context)));
  return levels;
}

// ---------------------------------------------------------------------------------------------
// relief()

py::object relief(const py::object& normals, const py::object& mask, const py::kwargs& kwargs) {
  ReliefCall call;
  apply_options(call, kwargs, "relief");
  br::validate(call.options);
  ProgressBridge bridge;
  bridge.set_callback(call.progress);
  call.options.progress = bridge.function();

  br::ReportContext context;
  const auto start = Clock::now();
  br::NormalImage image = image_from_array(normals, mask, call, context.load);
  context.seconds_before = {{"decode", seconds_since(start)}};
  // The image is this call's own copy of the array: given away, its normals are freed before
  // the solve.
  const br::ReliefResult result =
      without_gil(&bridge, [&] { return br::make_relief(std::move(image), call.options); });
  context.seconds_after = {{"total", seconds_since(start)}};
  return reliefs_of(result, call, context);
}

py::object depth_relief(const py::object& depth, const py::object& mask, const py::kwargs& kwargs) {
  ReliefCall call;
  call.options.method = br::Method::Direct;
  call.options.mesh = br::MeshMode::Error;
  apply_options(call, kwargs, "depth_relief");
  // As the command line: an error mesh within 0.2% of the height unless a stop rule is given.
  br::ReliefOptions& o = call.options;
  if (o.mesh == br::MeshMode::Error && o.max_error == 0 && o.max_error_fraction == 0 &&
      o.triangles == 0)
    o.max_error_fraction = 0.002;
  br::validate(call.options);
  ProgressBridge bridge;
  bridge.set_callback(call.progress);
  call.options.progress = bridge.function();

  br::ReportContext context;
  const auto start = Clock::now();
  br::DepthLoadReport loaded;
  const br::DepthImage image = depth_from_array(depth, mask, call, loaded);
  context.depth_load = loaded;
  context.seconds_before = {{"decode", seconds_since(start)}};
  const br::ReliefResult result =
      without_gil(&bridge, [&] { return br::make_relief(image, call.options); });
  context.seconds_after = {{"total", seconds_since(start)}};
  return reliefs_of(result, call, context);
}

// ---------------------------------------------------------------------------------------------
// ReliefSession

class Session {
 public:
  Session(const py::object& normals, const py::object& mask, const py::kwargs& kwargs)
      : bridge_(std::make_unique<ProgressBridge>()) {
    apply_options(call_, kwargs, "ReliefSession");
    if (call_.options.levels.size() != 1)
      invalid("a session keeps one level of detail: give one k", "levels");
    br::validate(call_.options);
    bridge_->set_callback(call_.progress);
    br::NormalImage image = image_from_array(normals, mask, call_, load_);
    // Later images are read with the convention this one was found to have.
    if (call_.normal_y == br::NormalY::Auto)
      call_.normal_y = load_.flipped_y ? br::NormalY::Down : br::NormalY::Up;
    br::ReliefOptions options = library_options(call_);
    session_ = without_gil(bridge_.get(), [&] {
      return std::make_unique<br::ReliefSession>(std::move(image), std::move(options));
    });
  }

  py::object level() {
    check_usable();
    return current_level();
  }

  py::object set_normals(const py::object& normals, const py::object& mask) {
    const Entry entry(*this);
    br::LoadReport load;
    if (mask.is_none()) {
      // The foreground stays the session's: decode with it as the mask.
      const br::NormalImage& current = session_->image();
      const py::array a = py::array::ensure(normals);
      if (a && a.ndim() == 3 && (a.shape(0) != current.height || a.shape(1) != current.width))
        invalid("the normals must have the session's size, " + std::to_string(current.height) +
                    " x " + std::to_string(current.width) + " pixels",
                "normals");
      py::array_t<bool> foreground = mask_array(current.foreground, current.width, current.height);
      br::NormalImage image = image_from_array(normals, foreground, call_, load);
      update([&] { session_->set_normals(std::move(image.normals)); });
    } else {
      br::NormalImage image = image_from_array(normals, mask, call_, load);
      update([&] { session_->set_image(std::move(image)); });
      load_ = load;
    }
    return current_level();
  }

  py::object set_options(const py::kwargs& kwargs) {
    const Entry entry(*this);
    ReliefCall next = call_;
    apply_options(next, kwargs, "set_options");
    for (const char* fixed : {"normal_y", "encoding", "max_pixels"})
      if (kwargs.contains(fixed))
        invalid(std::string(fixed) + " is how images are read: give it when the session is made",
                fixed);
    if (next.options.levels.size() != 1)
      invalid("a session keeps one level of detail: give one k", "levels");
    br::validate(next.options);
    br::ReliefOptions options = library_options(next);
    bridge_->set_callback(next.progress);  // this update already reports to the new callback
    try {
      update([&] { session_->set_options(std::move(options)); });
    } catch (...) {
      bridge_->set_callback(call_.progress);
      throw;
    }
    call_ = std::move(next);
    return current_level();
  }

  py::object remesh() {
    const Entry entry(*this);
    update([&] { session_->remesh(); });
    return current_level();
  }

  py::object last_update() const {
    check_usable();
    const br::ReliefSession::Update& u = session_->last_update();
    return update_type()(u.remeshed, u.refactored, u.seconds);
  }

  static py::object& update_type() {
    static py::object type;  // set at import
    return type;
  }

 private:
  // Marks the session busy for the length of a call that updates it: a session is not to be
  // entered meanwhile, from another thread (updates release the GIL) or from the progress
  // callback. The GIL makes the check and the mark one step.
  class Entry {
   public:
    explicit Entry(Session& session) : session_(session) {
      session_.check_usable();
      session_.busy_ = true;
    }
    ~Entry() { session_.busy_ = false; }
    Entry(const Entry&) = delete;
    Entry& operator=(const Entry&) = delete;

   private:
    Session& session_;
  };

  br::ReliefOptions library_options(const ReliefCall& call) const {
    br::ReliefOptions options = call.options;
    options.progress = bridge_->function();
    return options;
  }

  void check_usable() const {
    if (busy_) throw py::value_error("this ReliefSession is busy in another call");
    if (broken_)
      throw py::value_error(
          "this ReliefSession was interrupted during an update and may be inconsistent; make a "
          "new one");
  }

  // The current relief as Python sees it, converted once per update.
  py::object current_level() {
    if (level_.is_none()) {
      br::ReliefResult result;
      result.width = session_->image().width;
      result.height = session_->image().height;
      result.mesh = session_->options().mesh;
      result.levels.push_back(session_->level());
      br::ReportContext context;
      context.load = load_;
      level_ = py::cast(relief_of(result, 0, session_->options(), context));
    }
    return level_;
  }

  // A library update with the GIL released. The library refuses bad inputs before it changes
  // anything (and a relief it cannot scale leaves the last relief in place), so after an
  // InvalidInputError the session is still usable; after anything else (Ctrl-C, an exception
  // from progress, a failed solve) it may be half updated.
  template <class Work>
  void update(Work&& work) {
    level_ = py::none();
    try {
      without_gil(bridge_.get(), [&] {
        work();
        return 0;
      });
    } catch (const br::InvalidInputError&) {
      throw;
    } catch (...) {
      broken_ = true;
      throw;
    }
  }

  ReliefCall call_;
  std::unique_ptr<ProgressBridge> bridge_;  // its address is in the library's options
  br::LoadReport load_;
  std::unique_ptr<br::ReliefSession> session_;
  py::object level_ = py::none();
  bool busy_ = false;
  bool broken_ = false;
};

// ---------------------------------------------------------------------------------------------
// Meshes, images, rendering

// A mesh from (V, 3) vertices and (F, 3) vertex indices.
br::ReliefMesh mesh_of(const py::handle& vertices, const py::handle& triangles) {
  auto v = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(vertices);
  if (!v || v.ndim() != 2 || v.shape(1) != 3)
    invalid("vertices must be an array of shape (V, 3)", "vertices");
  py::array t_any = py::array::ensure(triangles);
  if (!t_any || t_any.ndim() != 2 || t_any.shape(1) != 3 ||
      (t_any.size() > 0 && py::str(t_any.dtype().attr("kind")).cast<std::string>() != "i" &&
       py::str(t_any.dtype().attr("kind")).cast<std::string>() != "u"))
    invalid("triangles must be an integer array of shape (F, 3)", "triangles");
  auto t = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(t_any);
  br::ReliefMesh mesh;
  mesh.vertices.resize(v.shape(0), 3);
  if (v.size()) std::memcpy(mesh.vertices.data(), v.data(), sizeof(double) * v.size());
  mesh.triangles.resize(t.shape(0), 3);
  const std::int64_t* p = t.data();
  for (py::ssize_t i = 0; i < t.size(); ++i) {
    if (p[i] < 0 || p[i] >= v.shape(0))
      invalid("triangle vertex index " + std::to_string(p[i]) + " is not in [0, " +
                  std::to_string(v.shape(0)) + ")",
              "triangles");
    mesh.triangles.data()[i] = static_cast<int>(p[i]);
  }
  return mesh;
}

// A mesh from (vertices, triangles), or from any object with .vertices and .triangles.
br::ReliefMesh mesh_of(const py::handle& mesh) {
  if (py::hasattr(mesh, "vertices") && py::hasattr(mesh, "triangles"))
    return mesh_of(mesh.attr("vertices"), mesh.attr("triangles"));
  if (py::isinstance<py::sequence>(mesh) && !py::isinstance<py::str>(mesh) && py::len(mesh) == 2)
    return mesh_of(mesh[py::int_(0)], mesh[py::int_(1)]);
  throw py::type_error(
      "a mesh is (vertices, triangles) or an object with .vertices and "
      ".triangles, not " +
      type_name(mesh));
}

py::tuple mesh_tuple(const br::ReliefMesh& mesh) {
  return py::make_tuple(rows_array(mesh.vertices), rows_array(mesh.triangles));
}

bool is_path(const py::handle& value) {
  return py::isinstance<py::str>(value) ||
         py::isinstance(value, py::module_::import("os").attr("PathLike"));
}

bool is_bytes(const py::handle& value) {
  return py::isinstance<py::bytes>(value) || py::isinstance<py::bytearray>(value) ||
         py::isinstance<py::memoryview>(value);
}

std::vector<std::uint8_t> bytes_of(const py::handle& value) {
  const py::buffer_info info = py::reinterpret_borrow<py::buffer>(value).request();
  if (info.itemsize != 1 || info.ndim != 1 || info.strides[0] != 1)
    throw py::type_error("expected a contiguous buffer of bytes");
  const auto* p = static_cast<const std::uint8_t*>(info.ptr);
  return {p, p + info.size};
}

py::tuple load_normal_image(const py::object& path, const py::object& normal_y,
                            const py::object& mask, long long max_pixels,
                            const std::string& background) {
  br::LoadOptions load;
  load.normal_y = normal_y_of(normal_y);
  load.background = br::parse_background(background);
  if (max_pixels <= 0) invalid("max_pixels must be > 0", "max_pixels");
  load.max_pixels = static_cast<std::size_t>(max_pixels);
  if (is_path(mask))
    load.mask_path = mask.cast<fs::path>().string();
  else if (is_bytes(mask))
    load.mask_file_bytes = bytes_of(mask);
  else if (!mask.is_none())
    load.mask_pixels = mask_pixels(mask);
  br::LoadReport report;
  br::NormalImage image;
  if (is_path(path)) {
    const std::string file = path.cast<fs::path>().string();
    image = without_gil(nullptr, [&] { return br::load_normal_image(file, load, &report); });
  } else if (is_bytes(path)) {
    const std::vector<std::uint8_t> bytes = bytes_of(path);
    image = without_gil(nullptr, [&] {
      return br::decode_normal_image(bytes.data(), bytes.size(), load, &report);
    });
  } else {
    throw py::type_error("path must be a path or the bytes of an image file, not " +
                         type_name(path));
  }
  py::dict info;
  info["channels"] = report.channels;
  info["bits"] = report.bits;
  info["background_from"] = report.background_from;
  info["background_decision"] = report.background_decision;
  info["background_pixels"] = report.background_pixels;
  info["background_colour"] = report.background_colour;
  info["warnings"] = report.warnings;
  info["foreground_pixels"] = report.foreground_pixels;
  info["repaired_pixels"] = report.repaired_pixels;
  info["flipped_y"] = report.flipped_y;
  info["normal_y_decision"] = report.normal_y_decision;
  info["curl_as_up"] = report.curl_as_up;
  info["curl_as_down"] = report.curl_as_down;
  return py::make_tuple(normals_array(image),
                        mask_array(image.foreground, image.width, image.height), info);
}

py::tuple render(const py::object& model, int size, const std::string& view,
                 const py::object& azimuth, const py::object& elevation, const py::object& up,
                 bool flat, double margin) {
  br::RenderOptions o;
  o.size = size;
  o.view = view;
  o.flat = flat;
  o.margin = margin;
  if (!up.is_none()) {
    const auto axis = cast_arg<std::vector<double>>("up", up, "three numbers");
    if (axis.size() != 3 || !(Eigen::Vector3d(axis[0], axis[1], axis[2]).norm() > 0))
      invalid("up must be three numbers, not all zero, such as (0, 0, 1)", "up");
    o.up = Eigen::Vector3d(axis[0], axis[1], axis[2]);
  }
  if (!azimuth.is_none() || !elevation.is_none()) {
    o.use_angles = true;
    o.azimuth_deg = azimuth.is_none() ? 0.0 : number("azimuth", azimuth);
    o.elevation_deg = elevation.is_none() ? 0.0 : number("elevation", elevation);
  }
  br::RenderedModel rendered;
  if (is_path(model)) {
    const std::string path = model.cast<fs::path>().string();
    rendered = without_gil(nullptr, [&] { return br::render_model(br::read_mesh(path), o); });
  } else {
    const br::ReliefMesh mesh = mesh_of(model);
    rendered = without_gil(nullptr, [&] { return br::render_model(mesh, o); });
  }
  const br::NormalImage& image = rendered.image;
  return py::make_tuple(normals_array(image),
                        mask_array(image.foreground, image.width, image.height),
                        image_array(rendered.depth, image.width, image.height));
}

// ---------------------------------------------------------------------------------------------
// Docstrings

constexpr const char* kModuleDoc = R"(Bas-relief meshes from normal images, with numpy arrays.

The Python face of the basrelief library: relief() runs the whole pipeline (features, adaptive
mesh, global blending solve, output scale, solid) on an (H, W, 3) normal image and returns the
mesh as numpy arrays with its report; ReliefSession keeps the factorised system for live edits.

Conventions (as the library's): pixel (col, row) with row 0 at the top is normals[row, col]; in
the plane x runs right and y up, z toward the viewer; triangles are counter-clockwise seen from
+z; heights are in pixels unless width_mm or height rescale the output.

Errors are basrelief.Error subclasses: InvalidInputError (a ValueError; .parameter names the
option concerned), IOError (an OSError) and SolverError (a RuntimeError).
)";

constexpr const char* kOptionsDoc = R"(
Options (keywords; None means "off"):
  mode            'adaptive' (the paper's feature-aware mesh), 'full' (a vertex per pixel) or
                  'error' (solve at full resolution, then the smallest mesh within max_error,
                  max_error_percent or triangles).
  k               Density exponent of rho = 1/d^k (adaptive): a number, a string such as '5/9',
                  a fractions.Fraction, or a list of them for one relief per level (then a list
                  is returned). Default 5/9.
  beta            Pull toward delta per square pixel (0 = pure integration). Default 0.1.
  delta           Height the relief is pulled toward, in pixels. Default 15.
  energy          'gradient' (isotropic, default) or 'paper' (Eq. 5).
  max_slope       Largest target slope; steeper (silhouette) normals are clamped. Default 5.
  facet_target    Adaptive facets' target slope: 'pixels' (mean of the full-resolution facets
                  under each, default) or 'vertices' (the paper's average of three normals).
  solver          'auto', 'mg' (multigrid CG), 'dct' (DCT-preconditioned CG) or 'direct'.
  tolerance       CG: relative residual to reach. Default 1e-7.
  max_iterations  CG: raise SolverError after this many iterations. Default 2000.
  cutout          Keep only the object and a rim, not a plaque over the whole image.
  diagonal        Split of the pixel quads of full grids: 'rising' (default) or 'falling'.
  triangles       Adaptive: about this many facets (within 2%); error: at most this many.
  max_error       Error mode: largest height error in output height units (mm with width_mm,
                  else the units of height, else pixels).
  max_error_percent  Error mode: largest height error in percent of the relief's height range.
  triangulation   Error mode: 'data' (diagonals that fit the heights: fewest triangles, the
                  default) or 'delaunay' (best-shaped triangles, about 20% more).
  density_scale   Multiplies the calibrated number of adaptive sites. Default 1.
  seed            Seed of the site sampling (same seed, same mesh). Default 1.
  cvt_iterations  Lloyd iterations at most. Default 3.
  canny_low, canny_high  Feature-line thresholds (default None: automatic).
  width_mm        Scale x, y and z so the mesh is this many millimetres wide.
  height          Rescale z so the highest point is at this height (mm with width_mm).
  solid           Close the relief with walls and a flat bottom (printable).
  base            With solid: thickness under the lowest point (default 5% of the width).
  origin          Where vertices start: 'image' (default: pixel centres from half a pixel, z = 0
                  on the background), or x, y from 0 and z = 0 at the 'bottom' (of the solid),
                  the 'top' or the 'center'. The report's heights.offset says how far it moved.
  compare_full    Adaptive: also solve at full resolution and report the error against it.
  appearance      State the appearance error (angle to the input normals) in the report.
  normal_y        Green channel of the array: 'up' (OpenGL, default), 'down' (DirectX) or 'auto'
                  (the sign whose slope field is closer to curl-free).
  background      Without mask: 'auto' (default: alpha, else the region of the border's one
                  uniform colour, else none), 'none', or a colour: 'white', 'black', 'grey',
                  '#rrggbb', 'r,g,b' (0-255). The report's input section says what it found.
  encoding        Float arrays: 'auto' (default), 'unit' (channel values c in [0, 1], read as
                  2c - 1) or 'components' (the normals' x, y, z in [-1, 1]). 'auto' reads an
                  array as components when some value is below -0.001, else as channel values:
                  give 'components' for normals that may have no negative value (such as the
                  output of load_normal_image or render). uint8/uint16 arrays always hold channel
                  values, like PNG files.
  max_pixels      Refuse larger images (memory grows about 500 bytes a pixel). Default 2**24.
  progress        A callable (stage, fraction) called with the GIL held: at the start (0.0) and
                  end (1.0) of each long stage and at most every 20 ms in between. An exception
                  it raises stops the run and propagates; so does Ctrl-C.
  method          How heights are made: 'paper' (the default of relief()), or, for
                  depth_relief(), 'direct' (its default: the depth is the relief), 'weyrich2007',
                  'sun2009' (our reading of those papers, with their defaults) or 'ji2014';
                  'paper' on a depth runs on the depth's normals.
  invert, depth_scale, blur, gamma
                  depth_relief() only: smaller values are nearer (a distance image); height of
                  one grey step (integer arrays) or unit (float arrays) in pixels (default: the
                  whole integer range is half the longer side; floats are pixels); Gaussian blur
                  of the heights (sigma, pixels); heights h become top * (h / top)^gamma.
)";

constexpr const char* kReliefDoc =
    R"(relief(normals, mask=None, *, mode='adaptive', k=5/9, beta=0.1, delta=15, energy='gradient', max_slope=5, facet_target='pixels', cutout=False, triangles=None, max_error=None, max_error_percent=None, density_scale=1, seed=1, cvt_iterations=3, width_mm=None, height=None, solid=False, base=None, origin='image', compare_full=False, appearance=False, normal_y='up', background='auto', encoding='auto', progress=None, ...) -> Relief | list[Relief]

Builds the bas-relief of a normal image.

normals  (H, W, 3) or (H, W, 4) array: float32/float64 (see encoding) or uint8/uint16 channel
         values as in a PNG (c / max read as 2c - 1). A fourth channel is alpha: < 0.5 is
         background (when no mask is given).
mask     Optional (H, W) bool or uint8 array, nonzero = object; it overrides alpha. Without
         either, the background is the border-connected pixels whose normal faces the viewer
         (within 2 degrees) or is (0, 0, 0).

Returns a Relief, or a list of them (one per k, in order) when k is a list.
Raises InvalidInputError for bad options or images, SolverError if the solve fails.
)";

constexpr const char* kDepthReliefDoc =
    R"(depth_relief(depth, mask=None, *, method='direct', mode='error', invert=False, depth_scale=None, blur=None, gamma=1, ...) -> Relief | list[Relief]

Builds a relief from a depth image or a heightmap (larger = nearer unless invert), as the
command line's `relief DEPTH --input depth` does. The default, mode='error', is a heightmap
mesher: the smallest mesh within max_error_percent=0.2 unless max_error, max_error_percent or
triangles says otherwise; width_mm, height and solid make it a printable part. mode='adaptive'
needs method='paper'.

depth    (H, W) array: uint8/uint16 grey values (as in a PNG: depth_scale pixels each) or
         float32/float64 values; or (H, W, 2), grey and alpha (< 0.5 of the range is background).
         NaN values are background.
mask     Optional (H, W) bool or uint8 array, nonzero = object; it overrides alpha, NaN and the
         background rule. Without either, the background is the border-connected constant value
         (see background).

Returns a Relief (report['input'] says how the depth was read), or a list of them when k is a
list. Raises InvalidInputError for bad options or images, SolverError if a solve fails.
)";

constexpr const char* kSessionDoc = R"(ReliefSession(normals, mask=None, **options)

A relief kept live for editing: the engine of an interactive editor. It keeps the planar mesh
and the factorised blending system, so new normals or a new delta cost a right-hand side and a
solve; other option changes rebuild only what they must (beta, energy, solver: a
refactorisation; mesh options: a remesh). The adaptive mesh still follows the features of the
image it was built from until remesh(); full and error modes are exact after every update.

Takes relief()'s arguments with one k. Updates release the GIL; a session must not be used from
two threads at once (a second call while one runs raises ValueError). After an update was
interrupted (by Ctrl-C or an exception from progress) the session refuses further use.
)";

}  // namespace

PYBIND11_MODULE(_basrelief, m) {
  m.doc() = kModuleDoc;
  m.attr("__version__") = BASRELIEF_VERSION;
  m.attr("REPORT_SCHEMA_VERSION") = br::kReportSchemaVersion;

  py::handle error = new_exception(
      m, "Error", py::make_tuple(py::handle(PyExc_Exception)),
      "Base of the errors basrelief raises; str(error) is one line meant for the user.");
  py::dict invalid_attributes;
  invalid_attributes["parameter"] = py::none();
  exception_types.invalid = new_exception(
      m, "InvalidInputError", py::make_tuple(error, py::handle(PyExc_ValueError)),
      "An input (an image, a mesh, an option) is not usable.\n\n.parameter names the option "
      "concerned as the library's options name it (e.g. 'beta', 'triangles', 'scale.height' "
      "for height=, 'scale.width_mm' for width_mm=, 'levels' for k=, 'mesh' for mode=, "
      "'max_error' for max_error_percent=), 'normals' or 'mask' for the arrays, or None.",
      invalid_attributes);
  exception_types.io = new_exception(m, "IOError", py::make_tuple(error, py::handle(PyExc_OSError)),
                                     "A file could not be read or written.");
  exception_types.solver =
      new_exception(m, "SolverError", py::make_tuple(error, py::handle(PyExc_RuntimeError)),
                    "The linear solve did not converge or produced non-finite values.");
  exception_types.error = error;
  py::register_exception_translator(translate_exception);

  Session::update_type() = py::module_::import("collections")
                               .attr("namedtuple")("Update", "remeshed refactored seconds",
                                                   py::arg("module") = "basrelief");

  py::class_<Relief>(m, "Relief",
                     "One relief: its mesh as written, its heights over the planar mesh, and its "
                     "report.")
      .def_readonly("vertices", &Relief::vertices,
                    "(V, 3) float64: the relief as written, in output units (mm with width_mm, "
                    "else pixels), closed when solid.")
      .def_readonly("triangles", &Relief::triangles,
                    "(F, 3) int32 vertex indices of vertices, counter-clockwise seen from +z / "
                    "from outside.")
      .def_readonly("heights", &Relief::heights,
                    "(Vp,) float64: heights of planar_vertices in pixels (background 0), before "
                    "output scaling.")
      .def_readonly("planar_vertices", &Relief::planar_vertices,
                    "(Vp, 2) float64: the planar mesh in pixel units, x right, y up (pixel "
                    "(col, row) has its centre at (col + 0.5, H - row - 0.5)).")
      .def_readonly("planar_triangles", &Relief::planar_triangles,
                    "(Fp, 3) int32: triangles of planar_vertices (the surface before any solid).")
      .def_readonly("report", &Relief::report,
                    "The report as a dict: the JSON of the command line's --report "
                    "(report['schema_version'] is its version).")
      .def_readonly("name", &Relief::name,
                    "The level's name when there are several (e.g. '5_9'), else ''.")
      .def_readonly("k", &Relief::k, "Adaptive: the density exponent; else 0.")
      .def_readonly("mode", &Relief::mode, "'adaptive', 'full' or 'error'.")
      .def_readonly("units", &Relief::units, "Units of vertices: 'mm' with width_mm, else 'px'.")
      .def_readonly("xy_scale", &Relief::xy_scale, "Output units per pixel in x and y.")
      .def_readonly("z_scale", &Relief::z_scale, "Output height units per pixel of height.")
      .def_property_readonly(
          "image_shape",
          [](const Relief& r) { return py::make_tuple(r.image_height, r.image_width); },
          "(H, W) of the normal image.")
      .def("__repr__", [](const Relief& r) {
        return "<basrelief.Relief " + r.mode + (r.name.empty() ? "" : " k=" + r.name) + ": " +
               std::to_string(r.vertices.shape(0)) + " vertices, " +
               std::to_string(r.triangles.shape(0)) + " triangles, " + r.units + ">";
      });

  {
    py::options options;
    options.disable_function_signatures();
    m.def("relief", &relief, py::arg("normals"), py::arg("mask") = py::none(),
          (std::string(kReliefDoc) + kOptionsDoc).c_str());

    m.def("depth_relief", &depth_relief, py::arg("depth"), py::arg("mask") = py::none(),
          (std::string(kDepthReliefDoc) + kOptionsDoc).c_str());

    py::class_<Session> session(m, "ReliefSession",
                                (std::string(kSessionDoc) + kOptionsDoc).c_str());
    Session::update_type().attr("__qualname__") = "ReliefSession.Update";
    session.attr("Update") = Session::update_type();
    session
        .def(py::init<const py::object&, const py::object&, const py::kwargs&>(),
             py::arg("normals"), py::arg("mask") = py::none(),
             "ReliefSession(normals, mask=None, **options)\n\nBuilds the first relief, as "
             "relief() with one k.")
        .def_property_readonly("level", &Session::level,
                               "level -> Relief\n\nThe current relief (a Relief, with its "
                               "report).")
        .def("set_normals", &Session::set_normals, py::arg("normals"), py::arg("mask") = py::none(),
             "set_normals(normals, mask=None) -> Relief\n\nNew normals of the same size, read "
             "as the first ones (normal_y, encoding). Without mask the foreground is kept and "
             "the kept factorisation re-solves; with a mask that changes the foreground, the "
             "mesh and the system are rebuilt.")
        .def("set_options", &Session::set_options,
             "set_options(**options) -> Relief\n\nChanges the given options (relief()'s, except "
             "normal_y, encoding and max_pixels), keeping the others, and redoes only what "
             "they need.")
        .def("remesh", &Session::remesh,
             "remesh() -> Relief\n\nRebuilds the planar mesh from the current normals (new "
             "features) and refactorises.")
        .def_property_readonly("last_update", &Session::last_update,
                               "last_update -> Update(remeshed, refactored, seconds)\n\nWhat "
                               "the last update (or the construction) had to redo.");
  }

  m.def(
      "load_normal_image", &load_normal_image, py::arg("path"), py::arg("normal_y") = "auto",
      py::arg("mask") = py::none(), py::arg("max_pixels") = 1LL << 24,
      py::arg("background") = "auto",
      R"(load_normal_image(path, normal_y='auto', mask=None, max_pixels=2**24, background='auto') -> (normals, foreground, info)

Reads a normal image (PNG 8/16-bit, TIFF, OpenEXR) and finds its background, as the command
line does. path: a file path, or the bytes of such a file (bytes, bytearray, memoryview).
normal_y: 'auto' (decided from the data), 'up' or 'down'. mask: optional, nonzero = object,
overriding alpha and the background rule: a mask image path, its bytes, or an (H, W) bool or
uint8 array. background: 'auto' (the mask, else alpha, else the region of the border's one
uniform colour, else none), 'none' (every pixel is object), 'mask' (needs mask), or a colour:
'white', 'black', 'grey', '#rrggbb' or 'r,g,b' (0-255).
Returns (normals, foreground, info): (H, W, 3) float32 unit normals (the components; background
(0, 0, 1)), (H, W) bool, and a dict of what was found and decided (channels, bits,
background_from, background_decision, background_pixels, background_colour, warnings,
foreground_pixels, repaired_pixels, flipped_y, normal_y_decision, curl_as_up, curl_as_down). Pass the normals to relief() with mask=foreground and encoding='components'.
Raises IOError for a missing or unreadable file, InvalidInputError for an unusable image.)");

  m.def("render", &render, py::arg("model"), py::arg("size") = 1024, py::arg("view") = "front",
        py::arg("azimuth") = py::none(), py::arg("elevation") = py::none(),
        py::arg("up") = py::none(), py::arg("flat") = false, py::arg("margin") = 0.05,
        R"(Renders a 3D model's camera-space normal image (orthographic ray casting).

model: a path (OBJ, PLY, STL, OFF, glTF/GLB), a (vertices, triangles) pair, or an object with
.vertices and .triangles (a Relief). size: pixels of the longest side. view: 'front', 'back',
'left', 'right', 'top' or 'bottom'; azimuth/elevation (degrees) replace it when given. up: the
model's up axis (default (0, 1, 0)). flat: facet normals instead of smooth vertex normals.
margin: empty border, a fraction of the longest side.
Returns (normals, foreground, depth): (H, W, 3) float32 components, (H, W) bool, and (H, W)
float32 distance toward the viewer from the farthest hit point in model units (0 outside).)");

  m.def(
      "read_mesh",
      [](const fs::path& path) {
        return mesh_tuple(without_gil(nullptr, [&] { return br::read_mesh(path.string()); }));
      },
      py::arg("path"),
      "Reads a triangle mesh (OBJ, PLY, STL, OFF, glTF/GLB), identical vertices joined.\n\n"
      "Returns (vertices (V, 3) float64, triangles (F, 3) int32).");

  m.def(
      "write_mesh",
      [](const fs::path& path, const py::object& vertices, const py::object& triangles) {
        const br::ReliefMesh mesh =
            triangles.is_none() ? mesh_of(vertices) : mesh_of(vertices, triangles);
        return without_gil(nullptr, [&] { return br::write_mesh(path.string(), mesh); });
      },
      py::arg("path"), py::arg("vertices"), py::arg("triangles") = py::none(),
      "Writes a mesh by extension: .stl (binary), .ply (binary), .obj (text), through a "
      "temporary file.\n\nvertices (V, 3) and triangles (F, 3), or a Relief (or any object with "
      ".vertices and .triangles) as the second argument. Returns the bytes written.");

  m.def(
      "make_solid",
      [](const py::object& vertices, const py::object& triangles, double base) {
        const br::ReliefMesh mesh = mesh_of(vertices, triangles);
        return mesh_tuple(without_gil(nullptr, [&] { return br::make_solid(mesh, base); }));
      },
      py::arg("vertices"), py::arg("triangles"), py::arg("base"),
      "Closes a height-field relief into a solid: walls down from every boundary edge and a "
      "flat bottom at min(z) - base.\n\nReturns (vertices, triangles) of a closed, outward-"
      "oriented mesh. Raises InvalidInputError if base <= 0 or the mesh is not a height field "
      "with a boundary.");

  m.def(
      "write_heightmap",
      [](const fs::path& path, const Relief& relief) {
        // The relief in pixel units: the planar mesh lifted to the heights.
        py::array xyz = py::module_::import("numpy").attr("column_stack")(
            py::make_tuple(relief.planar_vertices, relief.heights));
        const br::ReliefMesh mesh = mesh_of(xyz, relief.planar_triangles);
        return without_gil(nullptr, [&] {
          return br::write_heightmap(path.string(), mesh, relief.image_width, relief.image_height);
        });
      },
      py::arg("path"), py::arg("relief"),
      "write_heightmap(path, relief) -> float\n\nWrites a 16-bit greyscale PNG heightmap of a "
      "Relief (its heights in pixels over its image): black = 0, white = the highest point. "
      "Returns the white level in pixels.");
  m.def(
      "write_heightmap",
      [](const fs::path& path, const py::object& vertices, const py::object& triangles, int width,
         int height) {
        const br::ReliefMesh mesh = mesh_of(vertices, triangles);
        return without_gil(nullptr,
                           [&] { return br::write_heightmap(path.string(), mesh, width, height); });
      },
      py::arg("path"), py::arg("vertices"), py::arg("triangles"), py::arg("width"),
      py::arg("height"),
      "write_heightmap(path, vertices, triangles, width, height) -> float\n\nThe same for a "
      "height field in pixel units over a width x height image.");
}
