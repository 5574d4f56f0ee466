#include "sim/RayCaster.hpp"

#include <embree3/rtcore.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace scanbench {

namespace {

/// Embree calls this from C code: keep the message, report it after the call returns.
void onEmbreeError(void* user, RTCError code, const char* message) {
  auto* last = static_cast<std::string*>(user);
  *last = "Embree error " + std::to_string(int(code)) + ": " + (message ? message : "(no message)");
}

}  // namespace

RayCaster::RayCaster(const TriangleMesh& mesh) : RayCaster(std::vector<const TriangleMesh*>{&mesh}) {}

RayCaster::RayCaster(const std::vector<const TriangleMesh*>& meshes) {
  device_ = rtcNewDevice(nullptr);
  if (!device_) throw std::runtime_error("Embree: cannot create device");
  rtcSetDeviceErrorFunction(device_, onEmbreeError, &error_);
  scene_ = rtcNewScene(device_);
  rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_MEDIUM);
  for (const TriangleMesh* mesh : meshes) {
    meshes_.push_back(mesh);
    if (mesh->triangles.empty()) {  // nothing to attach; the ids of the others stay their index
      materials_.push_back(&mesh->materials);
      objects_.push_back(nullptr);
      continue;
    }
    RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0,
                                                          RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                          mesh->vertices.size()));
    for (std::size_t i = 0; i < mesh->vertices.size(); ++i)
      std::memcpy(v + 3 * i, mesh->vertices[i].data(), 3 * sizeof(float));
    auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0,
                                                             RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                             mesh->triangles.size()));
    for (std::size_t i = 0; i < mesh->triangles.size(); ++i)
      for (int k = 0; k < 3; ++k) t[3 * i + k] = static_cast<unsigned>(mesh->triangles[i][k]);
    rtcCommitGeometry(geom);
    // Geometry ids are given in order, so a hit's geomID is the mesh's index.
    rtcAttachGeometryByID(scene_, geom, static_cast<unsigned>(materials_.size()));
    rtcReleaseGeometry(geom);
    materials_.push_back(&mesh->materials);
    objects_.push_back(mesh->objects.size() == mesh->triangles.size() ? &mesh->objects : nullptr);
  }
  rtcCommitScene(scene_);
  if (rtcGetDeviceError(device_) != RTC_ERROR_NONE || !error_.empty())
    throw std::runtime_error(error_.empty() ? "Embree: scene build failed" : error_);
}

RayCaster::~RayCaster() {
  if (scene_) rtcReleaseScene(scene_);
  if (device_) rtcReleaseDevice(device_);
}

void RayCaster::castPacket(const Eigen::Vector3f& origin, const Eigen::Vector3f* const lanes[16], float max_range,
                           RayHit* const out[16], bool coherent, const Eigen::Vector3f* const origins[16]) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 packet;
  alignas(64) int valid[16];
  for (int k = 0; k < 16; ++k) {
    valid[k] = lanes[k] ? -1 : 0;
    const Eigen::Vector3f d = lanes[k] ? *lanes[k] : Eigen::Vector3f::UnitZ();
    const Eigen::Vector3f& o = origins && origins[k] ? *origins[k] : origin;
    packet.ray.org_x[k] = o.x();
    packet.ray.org_y[k] = o.y();
    packet.ray.org_z[k] = o.z();
    packet.ray.dir_x[k] = d.x();
    packet.ray.dir_y[k] = d.y();
    packet.ray.dir_z[k] = d.z();
    packet.ray.tnear[k] = 0.0f;
    packet.ray.tfar[k] = max_range;
    packet.ray.time[k] = 0.0f;
    packet.ray.mask[k] = 0xFFFFFFFFu;
    packet.ray.id[k] = k;
    packet.ray.flags[k] = 0;
    packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(valid, scene_, &context, &packet);
  for (int k = 0; k < 16; ++k) {
    if (!lanes[k]) continue;
    RayHit& h = *out[k];
    if (packet.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) {
      h = RayHit{};
      continue;
    }
    h.range = packet.ray.tfar[k];
    h.normal = Eigen::Vector3f(packet.hit.Ng_x[k], packet.hit.Ng_y[k], packet.hit.Ng_z[k]).normalized();
    h.triangle = packet.hit.primID[k];
    h.mesh = packet.hit.geomID[k];
    h.material = (*materials_[h.mesh])[h.triangle];
    h.object = objects_[h.mesh] ? (*objects_[h.mesh])[h.triangle] : 0;
  }
}

void RayCaster::castImage(const Eigen::Vector3f& origin,
                          const std::vector<Eigen::Vector3f>& directions, int width, int height,
                          float max_range, std::vector<RayHit>& hits) const {
  hits.resize(static_cast<std::size_t>(width) * height);  // every lane is written, hit or miss
  rays_cast_.fetch_add(hits.size(), std::memory_order_relaxed);
  const int tiles_x = (width + 3) / 4, tiles_y = (height + 3) / 4;
  tbb::parallel_for(0, tiles_y, [&](int ty) {
    const Eigen::Vector3f* lanes[16];
    RayHit* out[16];
    for (int tx = 0; tx < tiles_x; ++tx) {
      for (int k = 0; k < 16; ++k) {  // a 4x4 tile of camera rays: coherent
        const int u = tx * 4 + (k & 3), v = ty * 4 + (k >> 2);
        const bool inside = u < width && v < height;
        lanes[k] = inside ? &directions[v * width + u] : nullptr;
        out[k] = inside ? &hits[v * width + u] : nullptr;
      }
      castPacket(origin, lanes, max_range, out, true);
    }
  });
}

void RayCaster::castRays(const Eigen::Vector3f& origin, const std::vector<Eigen::Vector3f>& directions,
                         float max_range, std::vector<RayHit>& hits, bool coherent) const {
  castRayList(origin, nullptr, directions, max_range, hits, coherent);
}

void RayCaster::castRays(const std::vector<Eigen::Vector3f>& origins,
                         const std::vector<Eigen::Vector3f>& directions, float max_range,
                         std::vector<RayHit>& hits) const {
  if (origins.size() != directions.size()) throw std::invalid_argument("castRays: one origin per ray");
  castRayList(Eigen::Vector3f::Zero(), &origins, directions, max_range, hits, false);
}

void RayCaster::castRayList(const Eigen::Vector3f& origin, const std::vector<Eigen::Vector3f>* origins,
                            const std::vector<Eigen::Vector3f>& directions, float max_range,
                            std::vector<RayHit>& hits, bool coherent) const {
  hits.resize(directions.size());  // every lane is written, hit or miss
  rays_cast_.fetch_add(hits.size(), std::memory_order_relaxed);
  const int packets = static_cast<int>((directions.size() + 15) / 16);
  tbb::parallel_for(0, packets, [&](int p) {
    const Eigen::Vector3f* lanes[16];
    const Eigen::Vector3f* from[16];
    RayHit* out[16];
    for (int k = 0; k < 16; ++k) {
      const std::size_t i = std::size_t(p) * 16 + k;
      const bool in = i < directions.size();
      lanes[k] = in ? &directions[i] : nullptr;
      from[k] = in && origins ? &(*origins)[i] : nullptr;
      out[k] = in ? &hits[i] : nullptr;
    }
    castPacket(origin, lanes, max_range, out, coherent, origins ? from : nullptr);
  });
}

RayHit RayCaster::castRayHit(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction,
                             float max_range) const {
  rays_cast_.fetch_add(1, std::memory_order_relaxed);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = origin.x();
  rh.ray.org_y = origin.y();
  rh.ray.org_z = origin.z();
  rh.ray.dir_x = direction.x();
  rh.ray.dir_y = direction.y();
  rh.ray.dir_z = direction.z();
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = max_range;
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene_, &context, &rh);
  RayHit hit;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return hit;
  hit.range = rh.ray.tfar;
  hit.normal = Eigen::Vector3f(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z).normalized();
  hit.triangle = rh.hit.primID;
  hit.mesh = rh.hit.geomID;
  hit.material = (*materials_[hit.mesh])[hit.triangle];
  hit.object = objects_[hit.mesh] ? (*objects_[hit.mesh])[hit.triangle] : 0;
  return hit;
}

float RayCaster::intersectTriangle(unsigned mesh, unsigned triangle, const Eigen::Vector3f& origin,
                                   const Eigen::Vector3f& direction) const {
  // Moller-Trumbore, both faces.
  const TriangleMesh& m = *meshes_[mesh];
  const Eigen::Vector3i& t = m.triangles[triangle];
  const Eigen::Vector3f& a = m.vertices[std::size_t(t[0])];
  const Eigen::Vector3f e1 = m.vertices[std::size_t(t[1])] - a, e2 = m.vertices[std::size_t(t[2])] - a;
  const Eigen::Vector3f p = direction.cross(e2);
  const float det = e1.dot(p);
  if (std::abs(det) < 1e-12f) return 0.0f;  // the ray runs in the triangle's plane
  const float inv = 1.0f / det;
  const Eigen::Vector3f s = origin - a;
  const float b1 = s.dot(p) * inv;
  if (b1 < 0.0f || b1 > 1.0f) return 0.0f;
  const Eigen::Vector3f q = s.cross(e1);
  const float b2 = direction.dot(q) * inv;
  if (b2 < 0.0f || b1 + b2 > 1.0f) return 0.0f;
  const float range = e2.dot(q) * inv;
  return range > 0.0f ? range : 0.0f;
}

}  // namespace scanbench
