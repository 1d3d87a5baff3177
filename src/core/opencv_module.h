#pragma once
// What basrelief uses of OpenCV is in basrelief's OpenCV module (libbasrelief_cv, a library of its
// own beside libbasrelief; modules.h), opened by the stages that need it: feature lines and
// distances (adaptive meshes), the depth filters' blur, the triangulation picture and heat maps.
//
// Why: OpenCV's core and imgproc, with the LAPACK, BLAS, TBB, GLX and X11 libraries core needs,
// cost every run 8.4 M instructions of dynamic loading before `main` (callgrind: an empty program
// linked with basrelief's libraries, with and without them), two thirds of what was left of
// `basrelief --version`, and the default error-mode relief never calls OpenCV. Where Debian's
// BLAS is OpenBLAS, its start-up (threads, buffers) came with it too. OpenCV's API is C++, so the
// calls move into the module: plain buffers in, OpenCV's own functions on them, the same bits.

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "basrelief/heatmap.h"
#include "basrelief/types.h"

namespace basrelief::detail {

/// The module's functions. Buffers are row-major, `rows` x `cols`, owned by the caller, which
/// also sizes the outputs.
struct OpencvOps {
  /// 3 x 3 Sobel derivatives in x and y of a float plane, edges replicated (cv::Sobel).
  void (*sobel)(const float* plane, int rows, int cols, float* dx, float* dy);
  /// Canny's edges (L2 gradient) from precomputed 16-bit gradients: 255 on an edge, else 0.
  void (*canny)(const std::int16_t* gx, const std::int16_t* gy, int rows, int cols, double low,
                double high, std::uint8_t* edges);
  /// Exact Euclidean distance from each pixel to the nearest 0 of `mask` (cv::distanceTransform,
  /// DIST_L2, DIST_MASK_PRECISE).
  void (*distance)(const std::uint8_t* mask, int rows, int cols, float* distance);
  /// A Gaussian blur of standard deviation `sigma` pixels, edges replicated (cv::GaussianBlur).
  void (*gaussian_blur)(const float* plane, int rows, int cols, double sigma, float* blurred);
  /// OpenCV's Turbo colour map: 256 colours, R, G, B each.
  void (*turbo)(std::uint8_t* rgb);
  /// export.h's write_triangulation_picture to a stream, after its checks.
  void (*write_triangulation_picture)(std::ostream& out, const NormalImage& image,
                                      const PlanarMesh& mesh);
  /// heatmap.h's two heat maps to a stream, after their checks, in the scale given.
  void (*write_mesh_heatmap)(std::ostream& out, const ReliefMesh& mesh,
                             const std::vector<double>& per_vertex, const ColourScale& scale,
                             const HeatmapOptions& options);
  void (*write_pixel_heatmap)(std::ostream& out, int width, int height,
                              const std::vector<float>& values, const ColourScale& scale,
                              const HeatmapOptions& options);
};

/// The module's functions, opened on the first call; `purpose` says what needed them ("find the
/// feature lines"). \throw IOError when the module is missing (modules.h).
const OpencvOps& opencv_ops(const std::string& purpose);

// The module's side: the functions above, in the files that use OpenCV.
void turbo_rgb(std::uint8_t* rgb);
void write_triangulation_picture_cv(std::ostream& out, const NormalImage& image,
                                    const PlanarMesh& mesh);
void write_mesh_heatmap_cv(std::ostream& out, const ReliefMesh& mesh,
                           const std::vector<double>& per_vertex, const ColourScale& scale,
                           const HeatmapOptions& options);
void write_pixel_heatmap_cv(std::ostream& out, int width, int height,
                            const std::vector<float>& values, const ColourScale& scale,
                            const HeatmapOptions& options);

}  // namespace basrelief::detail

/// The module's one entry point (a C name, looked up with dlsym).
extern "C" const basrelief::detail::OpencvOps* basrelief_opencv_ops_v1();
