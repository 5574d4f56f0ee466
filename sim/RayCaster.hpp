#pragma once
/// Embree 3 ray caster over world meshes (one, or the tiles of a long world), casting pinhole
/// images as 16-ray packets.
#include <Eigen/Geometry>
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "core/TriangleMesh.hpp"

struct RTCDeviceTy;
struct RTCSceneTy;

namespace scanbench {

struct RayHit {
  float range = 0.0f;                 ///< distance along the unit ray; 0 = no hit
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  ///< unit geometric normal (world)
  unsigned triangle = 0;               ///< within its mesh
  unsigned mesh = 0;                   ///< which of the caster's meshes
  std::uint16_t material = 0;          ///< the triangle's material id
  std::uint16_t object = 0;            ///< the triangle's object id (a defect's id + 1; 0 none)
};

class RayCaster {
 public:
  /// Builds the Embree scene (robust flag: no cracks at shared rail-head edges). Throws
  /// std::runtime_error with Embree's own message on a device error.
  explicit RayCaster(const TriangleMesh& mesh);
  /// Over several meshes (kept alive by the caller); hits name their mesh.
  explicit RayCaster(const std::vector<const TriangleMesh*>& meshes);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// Casts one ray per pixel of a width x height image from `origin` along the unit world
  /// directions `directions` (row-major), with 4x4 pixel tiles as packets of 16, in parallel.
  void castImage(const Eigen::Vector3f& origin, const std::vector<Eigen::Vector3f>& directions,
                 int width, int height, float max_range, std::vector<RayHit>& hits) const;
  /// Casts rays of any directions from one origin, 16 at a time, in parallel. `coherent`: each
  /// 16 consecutive rays are close in direction (Embree traverses them as one packet).
  void castRays(const Eigen::Vector3f& origin, const std::vector<Eigen::Vector3f>& directions,
                float max_range, std::vector<RayHit>& hits, bool coherent = false) const;
  /// Casts rays each from its own origin (secondary rays), 16 at a time, in parallel.
  void castRays(const std::vector<Eigen::Vector3f>& origins, const std::vector<Eigen::Vector3f>& directions,
                float max_range, std::vector<RayHit>& hits) const;
  /// Range of the first hit along one unit ray, 0 if none within max_range.
  float castRay(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                float max_range) const {
    return castRayHit(origin, direction, max_range).range;
  }
  /// The first hit along one unit ray (range 0 if none within max_range).
  RayHit castRayHit(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                    float max_range) const;
  /// Where the unit ray meets one known triangle (either face; `mesh` and `triangle` as a hit
  /// names them), or 0 if it passes beside it or behind the origin. No traversal: nothing
  /// nearer is looked for. Not counted in raysCast().
  float intersectTriangle(unsigned mesh, unsigned triangle, const Eigen::Vector3f& origin,
                          const Eigen::Vector3f& direction) const;

 /// Rays cast so far by this caster (all threads), for throughput figures.
  std::uint64_t raysCast() const { return rays_cast_.load(std::memory_order_relaxed); }

 private:
  /// The rays of castRays, 16 at a time in parallel; `origins` (one per ray) or else `origin`.
  void castRayList(const Eigen::Vector3f& origin, const std::vector<Eigen::Vector3f>* origins,
                   const std::vector<Eigen::Vector3f>& directions, float max_range, std::vector<RayHit>& hits,
                   bool coherent) const;
  /// One packet of up to 16 rays (null lanes are off), their hits written through `out`.
  /// `origins`, if given, overrides `origin` lane by lane.
  void castPacket(const Eigen::Vector3f& origin, const Eigen::Vector3f* const lanes[16], float max_range,
                  RayHit* const out[16], bool coherent, const Eigen::Vector3f* const origins[16] = nullptr) const;

  RTCDeviceTy* device_ = nullptr;
  RTCSceneTy* scene_ = nullptr;
  mutable std::atomic<std::uint64_t> rays_cast_{0};
  std::string error_;  ///< last message of Embree's error callback
  std::vector<const TriangleMesh*> meshes_;                  ///< as given (kept alive by the caller)
  std::vector<const std::vector<std::uint16_t>*> materials_;  ///< per mesh, per triangle
  std::vector<const std::vector<std::uint16_t>*> objects_;    ///< per mesh, per triangle (null: none)
};

}  // namespace scanbench
