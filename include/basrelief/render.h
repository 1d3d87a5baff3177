#pragma once
/// \file render.h
/// Making normal images: from 3D models (ray casting with Embree) and from analytic height
/// fields (test patterns with known answers, the shipped example).

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "basrelief/types.h"

namespace basrelief {

/// A height field z(x, y) with its exact gradient, defined on the unit square [0,1]^2
/// (x right, y up); inside() says where the object is.
struct AnalyticSurface {
  std::function<double(double x, double y)> height;
  std::function<Eigen::Vector2d(double x, double y)> gradient;
  std::function<bool(double x, double y)> inside;
};

/// z = amplitude * sin(pi x) sin(pi y) on the square [margin, 1 - margin]^2 (rescaled to it).
AnalyticSurface sine_patch(double amplitude = 0.1, double margin = 0.1);
/// The cap of a sphere of radius `radius` cut at circle radius `rim` around (0.5, 0.5), z = 0 on
/// the rim.
AnalyticSurface spherical_cap(double radius = 0.45, double rim = 0.35);
/// z = amplitude * exp(-r^2 / (2 sigma^2)) around (0.5, 0.5), over the whole square.
AnalyticSurface gaussian_bump(double amplitude = 0.15, double sigma = 0.15);
/// An elongated Gaussian exp(-(u^2/su^2 + v^2/sv^2)/2) with axes (u, v) turned by `angle` from
/// (x, y), inside the disc of radius `rim` around (0.5, 0.5). Unlike the other shapes it has no
/// mirror symmetry in y (for angle not a multiple of 90 degrees), so it tells the y conventions
/// apart.
AnalyticSurface elliptic_bump(double amplitude = 0.12, double sigma_u = 0.2, double sigma_v = 0.07,
                              double angle = M_PI / 6, double rim = 0.45);
/// A square pyramid (creases along its diagonals and its base edges) of slope `slope`.
AnalyticSurface pyramid(double half_width = 0.35, double slope = 0.5);
/// The upper envelope of several surfaces: creases where they meet; inside where any is.
AnalyticSurface union_of(std::vector<AnalyticSurface> parts);
/// The scene of examples/medallion.png: a dome, a ring, a pyramid and small bumps.
AnalyticSurface medallion_scene();

/// Normal image of `surface` scaled to a width x height image: a pixel centre (x_px, y_px)
/// samples the surface at (x_px / width, y_px / width); heights scale by width, so slopes are
/// the same at every resolution.
NormalImage render_analytic_normals(const AnalyticSurface& surface, int width, int height);

/// Heights in pixels at the pixel centres (0 outside), with the scaling of
/// render_analytic_normals; width * height values, row-major from the top row.
std::vector<double> analytic_heights(const AnalyticSurface& surface, int width, int height);

/// A unit sphere around the origin as a closed, outward-oriented triangle mesh: `segments`
/// around the y axis, `rings` from pole to pole (2 * segments * (rings - 1) triangles).
ReliefMesh uv_sphere(int segments, int rings);

/// How to look at a model.
struct RenderOptions {
  int size = 1024;             ///< Pixels of the image's longest side.
  std::string view = "front";  ///< front, back, left, right, top, bottom (ignored with angles).
  bool use_angles = false;     ///< Use azimuth/elevation instead of view.
  double azimuth_deg = 0;      ///< Around the up axis, 0 = front (camera on +z), 90 = right.
  double elevation_deg = 0;    ///< Above the horizon.
  /// The model's up axis. Views and angles are those of a y-up model turned with it (the
  /// smallest rotation taking +y to `up`): with up = z, front looks along +y, top along -z.
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  double margin = 0.05;  ///< Empty border, a fraction of the longest side, each side.
  bool flat = false;     ///< Facet normals instead of angle-weighted vertex normals.
};

/// The oblique view of previews and heat maps (`--oblique`): from the left and below, so that a
/// raking light shows the relief's depth.
inline constexpr double kObliqueAzimuthDeg = -20, kObliqueElevationDeg = -50;

/// The view of a relief's preview as the command line draws it: `size` pixels, a 2% margin,
/// facet normals (smooth ones would blend the plaque's top with its walls across the large
/// background triangles), from the front or oblique.
RenderOptions relief_preview_view(bool oblique, int size);

/// The camera axes of a view in model coordinates, as render_model uses them: unit right, up and
/// back (from the model toward the viewer); a pixel's x grows along right, its height along back.
struct ViewFrame {
  Eigen::Vector3d right, up, back;
};

/// The axes of `options`' view (its view name or angles, turned with its up axis).
/// \throw InvalidInputError for an unknown view name, a zero up vector or a view along it.
ViewFrame view_frame(const RenderOptions& options);

/// A rendered model: camera-space normals (METHOD.md convention) with its mask, and depth.
struct RenderedModel {
  NormalImage image;
  /// Distance toward the viewer from the farthest hit point, in model units, per pixel (0 outside).
  std::vector<float> depth;
  double pixel_size = 0;  ///< Model units per pixel.
};

/// Orthographic render of a triangle mesh, fitted to the frame with the margin.
/// \throw InvalidInputError for an empty model, a non-finite or flat (zero-size) one, a view
/// along the up vector, or an absurd size.
RenderedModel render_model(const ReliefMesh& model, const RenderOptions& options = {});

/// The rendered depth as a depth image: heights in pixels of height (depth / pixel_size), 0 at
/// the farthest point seen (as load_depth_image measures a file's), and the render's mask.
DepthImage depth_image_of(const RenderedModel& rendered);

/// True for the extensions read_mesh reads (obj, ply, stl, off, gltf, glb).
bool is_model_path(const std::string& path);

}  // namespace basrelief
