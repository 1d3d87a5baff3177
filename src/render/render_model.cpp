// Orthographic ray casting of a triangle mesh with Embree: one ray per pixel centre.
#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>

#include "basrelief/render.h"
#include "core/ray_scene.h"

namespace basrelief {

namespace {

struct Camera {
  Eigen::Vector3d right, up, back;  // back points toward the viewer
};

Camera camera_for(const RenderOptions& o) {
  // Views are defined for a y-up model and turned with the model's up axis (the smallest
  // rotation taking +y to it), so that with --up 0,0,1 "front" looks at a z-up model from the
  // side, as it does a y-up one, and "top" from above.
  if (!(o.up.norm() > 0)) throw InvalidInputError("the up vector must not be zero", "up");
  const Eigen::Vector3d model_up = o.up.normalized();
  const Eigen::Matrix3d turn =
      model_up.y() < -1 + 1e-12
          ? Eigen::Matrix3d(Eigen::Vector3d(1, -1, -1).asDiagonal())
          : Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitY(), model_up)
                .toRotationMatrix();
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  Eigen::Vector3d back;  // from the model toward the camera, y-up frame
  if (o.use_angles) {
    const double az = o.azimuth_deg * M_PI / 180, el = o.elevation_deg * M_PI / 180;
    // Azimuth 0 is the front (+z), 90 the right (+x).
    back = std::cos(el) *
               (std::cos(az) * Eigen::Vector3d::UnitZ() + std::sin(az) * Eigen::Vector3d::UnitX()) +
           std::sin(el) * Eigen::Vector3d::UnitY();
  } else if (o.view == "front") {
    back = Eigen::Vector3d::UnitZ();
  } else if (o.view == "back") {
    back = -Eigen::Vector3d::UnitZ();
  } else if (o.view == "right") {
    back = Eigen::Vector3d::UnitX();
  } else if (o.view == "left") {
    back = -Eigen::Vector3d::UnitX();
  } else if (o.view == "top") {
    back = Eigen::Vector3d::UnitY();
    up = -Eigen::Vector3d::UnitZ();
  } else if (o.view == "bottom") {
    back = -Eigen::Vector3d::UnitY();
    up = Eigen::Vector3d::UnitZ();
  } else {
    throw InvalidInputError("unknown view '" + o.view +
                            "' (front, back, left, right, top, bottom)");
  }
  back = turn * back;
  up = turn * up;
  Camera cam;
  cam.back = back.normalized();
  const Eigen::Vector3d r = up.cross(cam.back);
  if (r.norm() < 1e-6)
    throw InvalidInputError("the view looks along the up vector; choose another up vector", "up");
  cam.right = r.normalized();
  cam.up = cam.back.cross(cam.right);
  return cam;
}

}  // namespace

RenderOptions relief_preview_view(bool oblique, int size) {
  RenderOptions view;
  view.size = size;
  view.margin = 0.02;
  view.flat = true;
  if (oblique) {
    view.use_angles = true;
    view.azimuth_deg = kObliqueAzimuthDeg;
    view.elevation_deg = kObliqueElevationDeg;
  }
  return view;
}

ViewFrame view_frame(const RenderOptions& options) {
  const Camera cam = camera_for(options);
  return {cam.right, cam.up, cam.back};
}

bool is_model_path(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".obj" || ext == ".ply" || ext == ".stl" || ext == ".off" || ext == ".gltf" ||
         ext == ".glb";
}

RenderedModel render_model(const ReliefMesh& model, const RenderOptions& options) {
  if (options.size < 8 || options.size > 16384)
    throw InvalidInputError("the image size must be between 8 and 16384 pixels (got " +
                                std::to_string(options.size) + ")",
                            "size");
  if (model.triangles.rows() == 0 || model.vertices.rows() == 0)
    throw InvalidInputError("the model has no triangles");
  if (!model.vertices.allFinite())
    throw InvalidInputError("the model has NaN or infinite coordinates");
  if (!(options.margin >= 0 && options.margin < 0.45))
    throw InvalidInputError("the margin must be in [0, 0.45)");
  const Camera cam = camera_for(options);
  const Eigen::Index nv = model.vertices.rows(), nf = model.triangles.rows();
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k)
      if (model.triangles(f, k) < 0 || model.triangles(f, k) >= nv)
        throw InvalidInputError("the model's triangle " + std::to_string(f) + " refers to vertex " +
                                std::to_string(model.triangles(f, k)) + ", but it has " +
                                std::to_string(nv) + " vertices");

  // Camera-space coordinates of the vertices, and their bounding box.
  Points3 local(nv, 3);
  double lo[3], hi[3];
  for (int k = 0; k < 3; ++k) {
    lo[k] = std::numeric_limits<double>::infinity();
    hi[k] = -lo[k];
  }
  for (Eigen::Index v = 0; v < nv; ++v) {
    const Eigen::Vector3d p = model.vertices.row(v).transpose();
    const double q[3] = {p.dot(cam.right), p.dot(cam.up), p.dot(cam.back)};
    for (int k = 0; k < 3; ++k) {
      local(v, k) = q[k];
      lo[k] = std::min(lo[k], q[k]);
      hi[k] = std::max(hi[k], q[k]);
    }
  }
  const Eigen::RowVector3d size3(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  const Eigen::RowVector3d centre(0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]),
                                  0.5 * (lo[2] + hi[2]));
  // Depths leave as float; a model larger than float's range (a few KB of STL can claim 1e38)
  // cannot be described in it.
  constexpr double kLargest = 1e36;
  if (!(size3.allFinite() && size3.maxCoeff() <= kLargest))
    throw InvalidInputError("the model is too large to render (extent " +
                            std::to_string(size3.maxCoeff()) + " model units; at most 1e36)");
  const double extent = std::max(size3.x(), size3.y());
  // Below this, 1 / extent overflows or the pixel size is denormal.
  if (!(extent > 1e-290)) throw InvalidInputError("the model has zero size in this view");
  const double span = extent / (1.0 - 2.0 * options.margin);  // model units across the longest side
  const double pixel = span / options.size;
  auto pixels = [&](double length) {
    return std::clamp(
        static_cast<int>(std::lround(length / pixel + 2 * options.margin * options.size)), 8,
        options.size);
  };
  const int width = pixels(size3.x()), height = pixels(size3.y());

  // The model is ray cast normalised to the view, centred on the origin with its extent 1: Embree
  // works in float and asserts on rays far from the origin (coordinates of 1e32 aborted it), and
  // small models lose nothing either. Depth (along the rays) is normalised on its own, which
  // leaves which facet a ray hits and where unchanged; normals come from the isotropic
  // coordinates below.
  const double scale = 1.0 / std::max(extent, size3.z());  // isotropic, for the normals
  const double depth_scale = size3.z() > 0 ? 1.0 / size3.z() : 1.0;
  const double lowest = size3.z() > 0 ? -0.5 : 0.0;  // the farthest point, normalised
  const double pixel_n = pixel / extent;             // pixel size in the ray caster's units
  const double x0 = -0.5 * width * pixel_n, y0 = -0.5 * height * pixel_n;  // image left, bottom

  // Normals in camera space: per facet, and angle-weighted per vertex.
  Points3 facet_normal(nf, 3);
  Points3 vertex_normal = Points3::Zero(nv, 3);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = (local.row(model.triangles(f, 0)) - centre).transpose() * scale,
                          b = (local.row(model.triangles(f, 1)) - centre).transpose() * scale,
                          c = (local.row(model.triangles(f, 2)) - centre).transpose() * scale;
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    facet_normal.row(f) =
        len > 0 ? Eigen::RowVector3d((n / len).transpose()) : Eigen::RowVector3d::Zero();
    if (!(len > 0)) continue;  // degenerate facets add nothing
    const Eigen::Vector3d p[3] = {a, b, c};
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d e1 = (p[(k + 1) % 3] - p[k]).normalized(),
                            e2 = (p[(k + 2) % 3] - p[k]).normalized();
      const double angle = std::acos(std::clamp(e1.dot(e2), -1.0, 1.0));
      vertex_normal.row(model.triangles(f, k)) += angle * facet_normal.row(f);
    }
  }
  for (Eigen::Index v = 0; v < nv; ++v) {
    const double len = vertex_normal.row(v).norm();
    if (len > 0) vertex_normal.row(v) /= len;
  }
  if (facet_normal.rowwise().squaredNorm().maxCoeff() == 0)
    throw InvalidInputError("every face of the model is degenerate (zero area)");

  const detail::RayScene rays(nv, model.triangles, [&](float* xyz) {
    for (Eigen::Index v = 0; v < nv; ++v) {
      xyz[3 * v + 0] = static_cast<float>((local(v, 0) - centre.x()) / extent);
      xyz[3 * v + 1] = static_cast<float>((local(v, 1) - centre.y()) / extent);
      xyz[3 * v + 2] = static_cast<float>((local(v, 2) - centre.z()) * depth_scale);
    }
  });

  RenderedModel out;
  out.pixel_size = pixel;
  NormalImage& image = out.image;
  image.width = width;
  image.height = height;
  image.normals.assign(image.pixel_count(), Eigen::Vector3f::UnitZ());
  image.foreground.assign(image.pixel_count(), 0);
  out.depth.assign(image.pixel_count(), 0.0f);
  const float start_z = 1.0f;  // above the model, which spans [-0.5, 0.5] in depth
#pragma omp parallel for schedule(dynamic, 8)
  for (int r = 0; r < height; ++r) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    for (int c = 0; c < width; ++c) {
      RTCRayHit hit{};
      hit.ray.org_x = static_cast<float>(x0 + (c + 0.5) * pixel_n);
      hit.ray.org_y = static_cast<float>(y0 + (height - r - 0.5) * pixel_n);
      hit.ray.org_z = start_z;
      hit.ray.dir_x = 0;
      hit.ray.dir_y = 0;
      hit.ray.dir_z = -1;
      hit.ray.tnear = 0;
      hit.ray.tfar = std::numeric_limits<float>::infinity();
      hit.ray.mask = ~0u;
      hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(rays.scene(), &context, &hit);
      if (hit.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
      const Eigen::Index f = hit.hit.primID;
      Eigen::Vector3d n;
      if (options.flat) {
        n = facet_normal.row(f).transpose();
      } else {
        const double u = hit.hit.u, v = hit.hit.v;
        n = (1 - u - v) * vertex_normal.row(model.triangles(f, 0)).transpose() +
            u * vertex_normal.row(model.triangles(f, 1)).transpose() +
            v * vertex_normal.row(model.triangles(f, 2)).transpose();
      }
      // Open or inward-oriented meshes: show the side that faces the camera.
      if (facet_normal(f, 2) < 0) n = -n;
      double len = n.norm();
      if (!(len > 1e-6)) {
        // Vertex normals cancelled (faces of opposite orientation meet there): the facet's own,
        // or facing the viewer when the facet is too thin to have one.
        n = facet_normal.row(f).transpose().cwiseAbs();
        len = n.norm();
        if (!(len > 0.5)) {
          n = Eigen::Vector3d::UnitZ();
          len = 1;
        }
      }
      const std::size_t i = image.index(c, r);
      image.normals[i] = (n / len).cast<float>();
      image.foreground[i] = 1;
      out.depth[i] = static_cast<float>((start_z - hit.ray.tfar - lowest) / depth_scale);
    }
  }
  return out;
}

DepthImage depth_image_of(const RenderedModel& rendered) {
  const NormalImage& image = rendered.image;
  if (rendered.depth.size() != image.pixel_count() ||
      image.foreground.size() != image.pixel_count())
    throw InvalidInputError("the rendered depth does not match the image's size");
  if (!(rendered.pixel_size > 0)) throw InvalidInputError("the render's pixel size must be > 0");
  DepthImage depth;
  depth.width = image.width;
  depth.height = image.height;
  depth.foreground = image.foreground;
  depth.heights.assign(image.pixel_count(), 0.0f);
  // From the farthest point seen, as a depth file is read: the object rests on the ground.
  double lowest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < depth.heights.size(); ++i)
    if (image.foreground[i]) lowest = std::min(lowest, static_cast<double>(rendered.depth[i]));
  for (std::size_t i = 0; i < depth.heights.size(); ++i)
    if (image.foreground[i])
      depth.heights[i] = static_cast<float>((rendered.depth[i] - lowest) / rendered.pixel_size);
  return depth;
}

}  // namespace basrelief
