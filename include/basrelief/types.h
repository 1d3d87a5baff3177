#pragma once
/// \file types.h
/// The plain data passed between basrelief's stages, and the library's exceptions.
///
/// Conventions (see ../shared/paper/METHOD.md), written once here:
/// - Image pixel (col, row), row 0 at the top, is stored at index row * width + col.
/// - Its centre in the plane is x = col + 0.5, y = height - row - 0.5: x to the right, y **up**.
/// - Normals are unit vectors (x right, y up, z toward the viewer), decoded from a channel value
///   c in [0,1] as 2c - 1.
/// - Heights z are in pixels until the user asks for a target height or physical units.
/// - Triangles are counter-clockwise seen from +z (from the viewer).

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace basrelief {

/// #V by 2 points, one per row.
using Points2 = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;
/// #V by 3 points, one per row.
using Points3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// #F by 3 vertex indices, counter-clockwise seen from +z.
using Triangles = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// A decoded normal image with its object mask.
struct NormalImage {
  int width = 0;
  int height = 0;
  /// width * height unit normals, row-major from the top row; background pixels hold (0,0,1).
  std::vector<Eigen::Vector3f> normals;
  /// width * height flags: 1 = object (foreground), 0 = background (held at height 0).
  std::vector<std::uint8_t> foreground;

  [[nodiscard]] std::size_t pixel_count() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
  [[nodiscard]] std::size_t index(int col, int row) const {
    return static_cast<std::size_t>(row) * static_cast<std::size_t>(width) +
           static_cast<std::size_t>(col);
  }
};

/// A depth image: a height field over the image grid, with its object mask.
struct DepthImage {
  int width = 0;
  int height = 0;
  /// width * height heights, row-major from the top row, in pixels of height (the unit of x and
  /// y), larger = nearer the viewer. Object heights are measured from the ground (the
  /// background's level); background pixels hold 0.
  std::vector<float> heights;
  /// width * height flags: 1 = object (foreground), 0 = background (held at height 0).
  std::vector<std::uint8_t> foreground;

  [[nodiscard]] std::size_t pixel_count() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
  [[nodiscard]] std::size_t index(int col, int row) const {
    return static_cast<std::size_t>(row) * static_cast<std::size_t>(width) +
           static_cast<std::size_t>(col);
  }
};

/// A triangulated domain in the image plane, before any height is known.
/// Serves both the full pixel grid and adaptive (resampled) meshes.
struct PlanarMesh {
  Points2 vertices;                 ///< #V by 2, pixel units, x right, y up.
  Triangles triangles;              ///< #F by 3, counter-clockwise.
  Points3 normals;                  ///< #V by 3 unit target normals at the vertices.
  std::vector<std::uint8_t> fixed;  ///< #V flags: 1 = background vertex, held at z = 0.
};

/// A relief: a height field over the plane, or (after make_solid) a closed solid.
struct ReliefMesh {
  Points3 vertices;     ///< #V by 3.
  Triangles triangles;  ///< #F by 3, counter-clockwise seen from outside / from +z.
};

/// Called by long stages with the stage's name and the fraction done, in [0, 1].
using ProgressCallback = std::function<void(const std::string& stage, double fraction)>;

/// Base of every exception the library throws. what() is one line, meant for the user.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// The input (an image, a mesh, an option) is not usable.
///
/// parameter() names the option concerned, as a field of the options struct that holds it (the
/// pipeline's ReliefOptions where the option is one of its fields), or is empty when no single
/// option is to blame. Front ends use it to name their own flag (the CLI appends it); the message
/// itself speaks of values. The names used by the I/O and output stages:
/// - "max_pixels": LoadOptions::max_pixels (an image or samples larger than the limit).
/// - "mask_path", "mask_file_bytes", "mask_pixels": LoadOptions' mask fields (a mask of another
///   size, or more than one of them given).
/// - "scale.height", "scale.width_mm": OutputScale::height and OutputScale::width_mm.
/// - "size", "up": RenderOptions::size and RenderOptions::up.
/// - "triangles": a triangle budget (ErrorMeshOptions::max_triangles, ReliefOptions::triangles).
/// - "bits": the bit depth argument of save_normal_image.
class InvalidInputError : public Error {
 public:
  explicit InvalidInputError(const std::string& message, std::string parameter = {})
      : Error(message), parameter_(std::move(parameter)) {}
  /// The option concerned (see above), or "".
  [[nodiscard]] const std::string& parameter() const noexcept { return parameter_; }

 private:
  std::string parameter_;
};
/// A file could not be read or written.
class IOError : public Error {
 public:
  using Error::Error;
};
/// The linear solve did not converge or produced non-finite values.
class SolverError : public Error {
 public:
  using Error::Error;
};

}  // namespace basrelief
