#pragma once
// One triangle mesh in an Embree scene, for the stages that cast rays at a model (render and
// schuller2014). Internal: Embree stays out of the public headers.

#include <embree3/rtcore.h>

#include <Eigen/Core>
#include <functional>
#include <memory>

#include "basrelief/types.h"

namespace basrelief::detail {

class RayScene {
 public:
  /// A committed scene of `triangles` over `vertex_count` vertices. `fill_vertices` writes the
  /// vertices' coordinates, 3 floats each, into the buffer it is given (Embree's own, so the
  /// model is not copied twice), in the coordinates the rays will be cast in.
  /// \throw Error if Embree cannot start, or cannot hold or build the scene.
  RayScene(Eigen::Index vertex_count, const Triangles& triangles,
           const std::function<void(float* xyz)>& fill_vertices);

  /// For rtcIntersect1 and the like; valid while this object lives.
  [[nodiscard]] RTCScene scene() const { return scene_.get(); }

 private:
  struct DeviceDeleter {
    void operator()(RTCDeviceTy* d) const { rtcReleaseDevice(d); }
  };
  struct SceneDeleter {
    void operator()(RTCSceneTy* s) const { rtcReleaseScene(s); }
  };
  std::unique_ptr<RTCDeviceTy, DeviceDeleter> device_;
  std::unique_ptr<RTCSceneTy, SceneDeleter> scene_;  // after device_: released before it
};

}  // namespace basrelief::detail
