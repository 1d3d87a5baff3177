#pragma once
/// \file render.h
/// Making normal images: from analytic height fields (test patterns with known answers, the
/// shipped example). Rendering 3D models comes with issue 4.

#include <cmath>
#include <functional>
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

}  // namespace basrelief
