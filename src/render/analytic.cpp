#include <cmath>

#include "basrelief/render.h"

namespace basrelief {

namespace {
const Eigen::Vector2d kCentre(0.5, 0.5);
}

AnalyticSurface sine_patch(double amplitude, double margin) {
  const double side = 1.0 - 2.0 * margin;
  AnalyticSurface s;
  s.inside = [=](double x, double y) {
    return x > margin && x < 1 - margin && y > margin && y < 1 - margin;
  };
  s.height = [=](double x, double y) {
    return amplitude * std::sin(M_PI * (x - margin) / side) * std::sin(M_PI * (y - margin) / side);
  };
  s.gradient = [=](double x, double y) {
    const double u = M_PI * (x - margin) / side, v = M_PI * (y - margin) / side;
    const double k = amplitude * M_PI / side;
    return Eigen::Vector2d(k * std::cos(u) * std::sin(v), k * std::sin(u) * std::cos(v));
  };
  return s;
}

AnalyticSurface spherical_cap(double radius, double rim) {
  const double base = std::sqrt(radius * radius - rim * rim);
  AnalyticSurface s;
  s.inside = [=](double x, double y) { return (Eigen::Vector2d(x, y) - kCentre).norm() < rim; };
  s.height = [=](double x, double y) {
    const double r2 = (Eigen::Vector2d(x, y) - kCentre).squaredNorm();
    return std::sqrt(std::max(radius * radius - r2, 0.0)) - base;
  };
  s.gradient = [=](double x, double y) {
    const Eigen::Vector2d d = Eigen::Vector2d(x, y) - kCentre;
    const double h = std::sqrt(std::max(radius * radius - d.squaredNorm(), 1e-12));
    return Eigen::Vector2d(-d / h);
  };
  return s;
}

AnalyticSurface gaussian_bump(double amplitude, double sigma) {
  AnalyticSurface s;
  s.inside = [](double, double) { return true; };
  s.height = [=](double x, double y) {
    return amplitude *
           std::exp(-(Eigen::Vector2d(x, y) - kCentre).squaredNorm() / (2 * sigma * sigma));
  };
  s.gradient = [=](double x, double y) {
    const Eigen::Vector2d d = Eigen::Vector2d(x, y) - kCentre;
    const double z = amplitude * std::exp(-d.squaredNorm() / (2 * sigma * sigma));
    return Eigen::Vector2d(-d * z / (sigma * sigma));
  };
  return s;
}

AnalyticSurface elliptic_bump(double amplitude, double sigma_u, double sigma_v, double angle,
                              double rim) {
  const Eigen::Vector2d u(std::cos(angle), std::sin(angle)), v(-std::sin(angle), std::cos(angle));
  AnalyticSurface s;
  s.inside = [=](double x, double y) { return (Eigen::Vector2d(x, y) - kCentre).norm() < rim; };
  auto value = [=](double x, double y) {
    const Eigen::Vector2d d = Eigen::Vector2d(x, y) - kCentre;
    const double a = d.dot(u) / sigma_u, b = d.dot(v) / sigma_v;
    return amplitude * std::exp(-0.5 * (a * a + b * b));
  };
  s.height = value;
  s.gradient = [=](double x, double y) {
    const Eigen::Vector2d d = Eigen::Vector2d(x, y) - kCentre;
    const double z = value(x, y);
    return Eigen::Vector2d(
        -z * (d.dot(u) / (sigma_u * sigma_u) * u + d.dot(v) / (sigma_v * sigma_v) * v));
  };
  return s;
}

AnalyticSurface pyramid(double half_width, double slope) {
  AnalyticSurface s;
  s.inside = [=](double x, double y) {
    return std::max(std::abs(x - 0.5), std::abs(y - 0.5)) < half_width;
  };
  s.height = [=](double x, double y) {
    return slope * (half_width - std::max(std::abs(x - 0.5), std::abs(y - 0.5)));
  };
  s.gradient = [=](double x, double y) {
    const double dx = x - 0.5, dy = y - 0.5;
    if (std::abs(dx) >= std::abs(dy)) return Eigen::Vector2d(dx > 0 ? -slope : slope, 0.0);
    return Eigen::Vector2d(0.0, dy > 0 ? -slope : slope);
  };
  return s;
}

AnalyticSurface union_of(std::vector<AnalyticSurface> parts) {
  // Index of the highest part that contains (x, y), or -1.
  auto top = [parts](double x, double y) {
    int best = -1;
    double best_z = 0;
    for (std::size_t i = 0; i < parts.size(); ++i) {
      if (!parts[i].inside(x, y)) continue;
      const double z = parts[i].height(x, y);
      if (best < 0 || z > best_z) {
        best = static_cast<int>(i);
        best_z = z;
      }
    }
    return best;
  };
  AnalyticSurface s;
  s.inside = [top](double x, double y) { return top(x, y) >= 0; };
  s.height = [top, parts](double x, double y) {
    const int i = top(x, y);
    return i < 0 ? 0.0 : parts[static_cast<std::size_t>(i)].height(x, y);
  };
  s.gradient = [top, parts](double x, double y) {
    const int i = top(x, y);
    return i < 0 ? Eigen::Vector2d::Zero().eval()
                 : parts[static_cast<std::size_t>(i)].gradient(x, y);
  };
  return s;
}

namespace {

AnalyticSurface translated(AnalyticSurface s, Eigen::Vector2d offset, double scale) {
  // s is defined around (0.5, 0.5) on the unit square; place it at `offset` at size `scale`.
  auto local = [=](double x, double y) {
    return Eigen::Vector2d((x - offset.x()) / scale + 0.5, (y - offset.y()) / scale + 0.5);
  };
  AnalyticSurface t;
  t.inside = [=](double x, double y) {
    const auto p = local(x, y);
    return s.inside(p.x(), p.y());
  };
  t.height = [=](double x, double y) {
    const auto p = local(x, y);
    return scale * s.height(p.x(), p.y());
  };
  t.gradient = [=](double x, double y) {
    const auto p = local(x, y);
    return s.gradient(p.x(), p.y());
  };
  return t;
}

AnalyticSurface ring(double radius, double tube) {
  AnalyticSurface s;
  auto dist = [=](double x, double y) { return (Eigen::Vector2d(x, y) - kCentre).norm() - radius; };
  s.inside = [=](double x, double y) { return std::abs(dist(x, y)) < tube; };
  s.height = [=](double x, double y) {
    const double d = dist(x, y);
    return std::sqrt(std::max(tube * tube - d * d, 0.0));
  };
  s.gradient = [=](double x, double y) {
    const Eigen::Vector2d p = Eigen::Vector2d(x, y) - kCentre;
    const double r = std::max(p.norm(), 1e-12), d = r - radius;
    const double z = std::sqrt(std::max(tube * tube - d * d, 1e-12));
    return Eigen::Vector2d(-d / z * p / r);
  };
  return s;
}

}  // namespace

AnalyticSurface medallion_scene() {
  // Heights are kept low relative to widths so the scene reads as a relief already.
  std::vector<AnalyticSurface> parts;
  parts.push_back(ring(0.4, 0.045));
  parts.push_back(translated(spherical_cap(0.3, 0.2), {0.5, 0.56}, 1.0));
  parts.push_back(translated(pyramid(0.35, 0.6), {0.5, 0.2}, 0.3));
  for (int k = 0; k < 6; ++k) {
    const double a = M_PI * (0.15 + 0.7 * k / 5.0);
    parts.push_back(translated(gaussian_bump(0.12, 0.12),
                               {0.5 + 0.3 * std::cos(a), 0.5 + 0.3 * std::sin(a)}, 0.18));
  }
  // The Gaussians are everywhere "inside"; confine each to a disc around its centre.
  for (std::size_t i = 3; i < parts.size(); ++i) {
    auto inner = parts[i];
    parts[i].inside = [inner](double x, double y) {
      return inner.inside(x, y) && inner.height(x, y) > 0.004;
    };
    parts[i].height = [inner](double x, double y) { return inner.height(x, y) - 0.004; };
  }
  return union_of(std::move(parts));
}

ReliefMesh uv_sphere(int segments, int rings) {
  if (segments < 3 || rings < 2)
    throw InvalidInputError("a sphere needs at least 3 segments and 2 rings");
  ReliefMesh m;
  m.vertices.resize(2 + segments * (rings - 1), 3);
  m.vertices.row(0) << 0, 1, 0;
  m.vertices.row(1) << 0, -1, 0;
  for (int r = 1; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const double theta = M_PI * r / rings, phi = 2 * M_PI * s / segments;
      m.vertices.row(2 + (r - 1) * segments + s) << std::sin(theta) * std::cos(phi),
          std::cos(theta), std::sin(theta) * std::sin(phi);
    }
  m.triangles.resize(2 * segments * (rings - 1), 3);
  Eigen::Index f = 0;
  auto at = [&](int r, int s) { return 2 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) {
    m.triangles.row(f++) << 0, at(1, s + 1), at(1, s);
    m.triangles.row(f++) << 1, at(rings - 1, s), at(rings - 1, s + 1);
    for (int r = 1; r + 1 < rings; ++r) {
      m.triangles.row(f++) << at(r, s), at(r, s + 1), at(r + 1, s);
      m.triangles.row(f++) << at(r, s + 1), at(r + 1, s + 1), at(r + 1, s);
    }
  }
  return m;
}

NormalImage render_analytic_normals(const AnalyticSurface& surface, int width, int height) {
  NormalImage image;
  image.width = width;
  image.height = height;
  image.normals.assign(image.pixel_count(), Eigen::Vector3f::UnitZ());
  image.foreground.assign(image.pixel_count(), 0);
  const double unit = 1.0 / width;
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      const double x = (c + 0.5) * unit, y = (height - r - 0.5) * unit;
      if (!surface.inside(x, y)) continue;
      const Eigen::Vector2d g = surface.gradient(x, y);
      const std::size_t i = image.index(c, r);
      image.normals[i] = Eigen::Vector3d(-g.x(), -g.y(), 1.0).normalized().cast<float>();
      image.foreground[i] = 1;
    }
  }
  return image;
}

std::vector<double> analytic_heights(const AnalyticSurface& surface, int width, int height) {
  std::vector<double> z(static_cast<std::size_t>(width) * height, 0.0);
  const double unit = 1.0 / width;
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const double x = (c + 0.5) * unit, y = (height - r - 0.5) * unit;
      if (surface.inside(x, y))
        z[static_cast<std::size_t>(r) * width + c] = width * surface.height(x, y);
    }
  return z;
}

}  // namespace basrelief
