#include "core/ray_scene.h"

namespace basrelief::detail {

RayScene::RayScene(Eigen::Index vertex_count, const Triangles& triangles,
                   const std::function<void(float* xyz)>& fill_vertices) {
  device_.reset(rtcNewDevice("threads=0"));
  if (!device_) throw Error("cannot start the ray tracer (Embree)");
  scene_.reset(rtcNewScene(device_.get()));
  RTCGeometry geometry = rtcNewGeometry(device_.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                         RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                         static_cast<std::size_t>(vertex_count)));
  auto* ib = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                              3 * sizeof(unsigned), static_cast<std::size_t>(triangles.rows())));
  if (!scene_ || !geometry || !vb || !ib) {
    if (geometry) rtcReleaseGeometry(geometry);
    throw Error("the ray tracer (Embree) could not hold the model (out of memory?)");
  }
  fill_vertices(vb);
  for (Eigen::Index f = 0; f < triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) ib[3 * f + k] = static_cast<unsigned>(triangles(f, k));
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(scene_.get(), geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(scene_.get());
  if (rtcGetDeviceError(device_.get()) != RTC_ERROR_NONE)
    throw Error("the ray tracer (Embree) could not build its scene (out of memory?)");
}

}  // namespace basrelief::detail
