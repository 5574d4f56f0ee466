#include "core/PointMap.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <nanoflann.hpp>
#include <sstream>
#include <stdexcept>

#include "core/AtomicFile.hpp"
#include "core/Error.hpp"

namespace scanbench {

namespace {

constexpr int kKeyBits = 21;
constexpr std::int64_t kKeyOffset = std::int64_t{1} << (kKeyBits - 1);
constexpr std::uint64_t kKeyMask = (std::uint64_t{1} << kKeyBits) - 1;

/// A point's voxel cell indices.
Eigen::Matrix<std::int64_t, 3, 1> cellOf(const Eigen::Vector3d& p, double inv_voxel) {
  return (p * inv_voxel).array().floor().cast<std::int64_t>().matrix();
}

std::uint64_t voxelKey(const Eigen::Matrix<std::int64_t, 3, 1>& cell) {
  const auto k = [](std::int64_t c) { return static_cast<std::uint64_t>(c + kKeyOffset) & kKeyMask; };
  return (k(cell.x()) << (2 * kKeyBits)) | (k(cell.y()) << kKeyBits) | k(cell.z());
}

constexpr std::int64_t kTileOffset = std::int64_t{1} << 31;

/// floor(a / b) for b > 0.
inline std::int64_t floorDiv(std::int64_t a, std::int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

/// The tile of a voxel, from its own cell indices (so a voxel never straddles two tiles).
std::uint64_t tileKey(const Eigen::Matrix<std::int64_t, 3, 1>& cell, std::int64_t tile_voxels) {
  const auto k = [&](std::int64_t c) { return static_cast<std::uint64_t>(floorDiv(c, tile_voxels) + kTileOffset) & 0xFFFFFFFFu; };
  return (k(cell.x()) << 32) | k(cell.y());
}

}  // namespace

VoxelAccumulator::VoxelAccumulator(double voxel_m, double tile_m)
    : voxel_m_(voxel_m),
      tile_voxels_(std::max<std::int64_t>(1, std::llround(tile_m / voxel_m))),
      tile_m_(double(tile_voxels_) * voxel_m) {}

void VoxelAccumulator::integrate(const OrganizedCloud& cloud, const Eigen::Isometry3d& T_map_cam,
                                 int stride, std::pair<double, double> x_range) {
  const double inv = 1.0 / voxel_m_;
  const std::uint32_t frame = ++frames_;
  const Eigen::Vector2d origin = T_map_cam.translation().head<2>();
  double reach2 = reach_m_ * reach_m_;
  // Neighbouring pixels mostly fall in one tile: its lookup is kept (nodes of an unordered_map
  // stay where they are when it grows).
  std::uint64_t tile_key = ~std::uint64_t{0};
  Tile* tile = nullptr;
  for (int v = 0; v < cloud.height; v += stride) {
    for (int u = 0; u < cloud.width; u += stride) {
      const int i = cloud.index(u, v);
      if (!cloud.has_normal[i] && !cloud.edge_normal[i]) continue;
      const Eigen::Vector3d p = T_map_cam * cloud.points[i].cast<double>();
      if (!(p.x() >= x_range.first && p.x() < x_range.second)) continue;
      const Eigen::Matrix<std::int64_t, 3, 1> cell = cellOf(p, inv);  // once for the voxel, its tile and offset
      const std::uint64_t tk = tileKey(cell, tile_voxels_);
      if (tk != tile_key || !tile) {
        const auto [it, inserted] = tiles_.try_emplace(tk);
        if (inserted && finished_tiles_.count(tk)) it->second.reopened = true;
        tile = &it->second;
        tile_key = tk;
      }
      reach2 = std::max(reach2, (p.head<2>() - origin).squaredNorm());
      const auto [vit, opened] = tile->voxels.try_emplace(voxelKey(cell));
      if (opened) {
        ++open_voxels_;
        if (tile->reopened) ++reopened_voxels_;
      }
      Sum& s = vit->second;
      s.position += p;
      const Eigen::Vector3f q = (p - cell.cast<double>() * voxel_m_).cast<float>();
      s.moments[0] += q.x() * q.x(), s.moments[1] += q.x() * q.y(), s.moments[2] += q.x() * q.z();
      s.moments[3] += q.y() * q.y(), s.moments[4] += q.y() * q.z(), s.moments[5] += q.z() * q.z();
      s.offsets[0] += q.x(), s.offsets[1] += q.y(), s.offsets[2] += q.z();
      s.normal += T_map_cam.linear() * cloud.normals[i].cast<double>();
      if (!cloud.bgr.empty()) {
        const cv::Vec3b c = cloud.bgr.at<cv::Vec3b>(v, u);
        s.rgb += Eigen::Vector3d(c[2], c[1], c[0]);
      }
      ++s.count;
      if (s.last_frame != frame) {
        s.last_frame = frame;
        ++s.frames;
      }
    }
  }
  reach_m_ = std::sqrt(reach2);
}

std::size_t VoxelAccumulator::finishOutOfReach(const std::vector<Eigen::Vector3d>& origins, double margin_m) {
  if (origins.empty()) return 0;
  const double limit = reach_m_ + margin_m;
  std::vector<std::uint64_t> done;
  for (const auto& [key, tile] : tiles_) {
    const double x0 = double(std::int64_t(key >> 32) - kTileOffset) * tile_m_;
    const double y0 = double(std::int64_t(key & 0xFFFFFFFFu) - kTileOffset) * tile_m_;
    bool far = true;
    for (const Eigen::Vector3d& o : origins) {
      const double dx = std::max({x0 - o.x(), o.x() - (x0 + tile_m_), 0.0});
      const double dy = std::max({y0 - o.y(), o.y() - (y0 + tile_m_), 0.0});
      if (dx * dx + dy * dy <= limit * limit) {
        far = false;
        break;
      }
    }
    if (far) done.push_back(key);
  }
  std::sort(done.begin(), done.end());
  std::size_t finished = 0;
  std::vector<std::pair<std::uint64_t, const Sum*>> sums;
  for (const std::uint64_t key : done) {
    const auto it = tiles_.find(key);
    sums.clear();
    for (const auto& [k, sum] : it->second.voxels) sums.emplace_back(k, &sum);
    appendInKeyOrder(&sums, &finished_);
    finished += sums.size();
    open_voxels_ -= sums.size();
    finished_tiles_.insert(key);
    tiles_.erase(it);
  }
  return finished;
}

MapPoint VoxelAccumulator::toPoint(const Sum& s) {
  MapPoint p;
  p.position = (s.position / s.count).cast<float>();
  const double nn = s.normal.norm();
  p.normal = nn > 0 ? Eigen::Vector3f((s.normal / nn).cast<float>()) : Eigen::Vector3f::UnitZ();
  const Eigen::Vector3d c = s.rgb / s.count;
  for (int k = 0; k < 3; ++k) p.rgb[k] = static_cast<std::uint8_t>(std::clamp(std::lround(c[k]), 0L, 255L));
  p.observations = s.count;
  p.frames = s.frames;
  // About the voxel's own corner, the one every point's offset was taken from.
  const Eigen::Vector3d m = Eigen::Vector3d(s.offsets[0], s.offsets[1], s.offsets[2]) / s.count;
  const auto& k = s.moments;
  Eigen::Matrix3d C;
  C << k[0], k[1], k[2], k[1], k[3], k[4], k[2], k[4], k[5];
  C = C / s.count - m * m.transpose();
  const Eigen::Vector3d n = p.normal.cast<double>();
  p.spread_m = float(std::sqrt(std::max(0.0, n.dot(C * n))));
  return p;
}

std::vector<MapPoint> VoxelAccumulator::points(std::uint32_t min_observations) const {
  std::vector<MapPoint> out;
  out.reserve(finished_.size() + open_voxels_);
  for (const MapPoint& p : finished_)
    if (p.observations >= min_observations) out.push_back(p);
  appendOpen(min_observations, &out);
  return out;
}

void VoxelAccumulator::appendInKeyOrder(std::vector<std::pair<std::uint64_t, const Sum*>>* sums,
                                        std::vector<MapPoint>* out) {
  std::sort(sums->begin(), sums->end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  out->reserve(out->size() + sums->size());
  for (const auto& [key, s] : *sums) out->push_back(toPoint(*s));
}

void VoxelAccumulator::appendOpen(std::uint32_t min_observations, std::vector<MapPoint>* out) const {
  std::vector<std::pair<std::uint64_t, const Sum*>> sums;
  sums.reserve(open_voxels_);
  for (const auto& [tk, tile] : tiles_)
    for (const auto& [key, sum] : tile.voxels)
      if (sum.count >= min_observations) sums.emplace_back(key, &sum);
  appendInKeyOrder(&sums, out);
}

std::vector<MapPoint> VoxelAccumulator::takeFinished() {
  std::vector<MapPoint> out = std::move(finished_);
  finished_ = {};
  return out;
}

std::vector<MapPoint> VoxelAccumulator::takePoints(std::uint32_t min_observations) {
  std::vector<MapPoint> out = std::move(finished_);
  finished_ = {};
  out.erase(std::remove_if(out.begin(), out.end(), [&](const MapPoint& p) { return p.observations < min_observations; }),
            out.end());
  appendOpen(min_observations, &out);
  tiles_.clear();
  finished_tiles_.clear();
  open_voxels_ = reopened_voxels_ = 0;
  return out;
}

struct PointMap::Index {
  struct Adaptor {
    const std::vector<MapPoint>* pts;
    std::size_t kdtree_get_point_count() const { return pts->size(); }
    float kdtree_get_pt(std::size_t i, std::size_t d) const { return (*pts)[i].position[d]; }
    template <class BBox>
    bool kdtree_get_bbox(BBox&) const { return false; }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<
      nanoflann::L2_Simple_Adaptor<float, Adaptor>, Adaptor, 3, std::size_t>;
  Adaptor adaptor;
  Tree tree;
  explicit Index(const std::vector<MapPoint>* pts)
      : adaptor{pts}, tree(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {
    tree.buildIndex();
  }
};

PointMap::PointMap(std::vector<MapPoint> points)
    : points_(std::move(points)), index_(std::make_unique<Index>(&points_)) {}
PointMap::~PointMap() = default;
PointMap::PointMap(PointMap&& o) noexcept
    : points_(std::move(o.points_)), index_(std::move(o.index_)) {
  if (index_) index_->adaptor.pts = &points_;
}
PointMap& PointMap::operator=(PointMap&& o) noexcept {
  points_ = std::move(o.points_);
  index_ = std::move(o.index_);
  if (index_) index_->adaptor.pts = &points_;
  return *this;
}

bool PointMap::nearest(const Eigen::Vector3d& query, double max_distance_m, std::size_t* index,
                       double* squared_distance) const {
  if (points_.empty()) return false;
  const float q[3] = {float(query.x()), float(query.y()), float(query.z())};
  std::size_t i = 0;
  float d2 = 0;
  nanoflann::KNNResultSet<float, std::size_t> result(1);
  result.init(&i, &d2);
  index_->tree.findNeighbors(result, q, nanoflann::SearchParams());
  if (d2 > max_distance_m * max_distance_m) return false;
  *index = i;
  *squared_distance = d2;
  return true;
}

void PointMap::within(const Eigen::Vector3d& query, double radius_m, std::vector<std::size_t>* out) const {
  out->clear();
  if (points_.empty()) return;
  const float q[3] = {float(query.x()), float(query.y()), float(query.z())};
  std::vector<std::pair<std::size_t, float>> found;
  nanoflann::SearchParams params;
  params.sorted = false;
  index_->tree.radiusSearch(q, float(radius_m * radius_m), found, params);
  out->reserve(found.size());
  for (const auto& f : found) out->push_back(f.first);
}

namespace {

/// The header for `count` vertices, always the same length (the comment takes up the count's
/// digits), so that a streamed file's header is rewritten in place.
std::string plyHeader(std::size_t count) {
  const std::string n = std::to_string(count);
  return "ply\nformat binary_little_endian 1.0\ncomment scanbench map" + std::string(20 - n.size(), ' ') +
         "\nelement vertex " + n + "\n" +
         "property float x\nproperty float y\nproperty float z\n"
         "property float nx\nproperty float ny\nproperty float nz\n"
         "property uchar red\nproperty uchar green\nproperty uchar blue\n"
         "property uint observations\nproperty float spread\nproperty uint frames\nend_header\n";
}

void writeVertices(std::ostream& out, const std::vector<MapPoint>& points) {
  std::vector<char> buf;
  buf.reserve(points.size() * 39);
  for (const auto& p : points) {
    const float f[6] = {p.position.x(), p.position.y(), p.position.z(),
                        p.normal.x(),   p.normal.y(),   p.normal.z()};
    const char* fb = reinterpret_cast<const char*>(f);
    buf.insert(buf.end(), fb, fb + sizeof f);
    buf.insert(buf.end(), p.rgb.begin(), p.rgb.end());
    const char* ob = reinterpret_cast<const char*>(&p.observations);
    buf.insert(buf.end(), ob, ob + 4);
    const char* sb = reinterpret_cast<const char*>(&p.spread_m);
    buf.insert(buf.end(), sb, sb + 4);
    const char* nb = reinterpret_cast<const char*>(&p.frames);
    buf.insert(buf.end(), nb, nb + 4);
  }
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
}

}  // namespace

struct PlyMapWriter::File {
  explicit File(const std::string& p) : path(p), out(p, true) {}
  std::string path;
  AtomicOfstream out;
};

PlyMapWriter::PlyMapWriter(const std::string& path) : file_(std::make_unique<File>(path)) {
  file_->out.stream() << plyHeader(0);
}
PlyMapWriter::~PlyMapWriter() = default;

void PlyMapWriter::append(const std::vector<MapPoint>& points) {
  if (committed_) throw std::runtime_error(file_->path + ": append after commit");
  writeVertices(file_->out.stream(), points);
  if (!file_->out.stream()) throw std::runtime_error(file_->path + ": write failed");
  count_ += points.size();
}

void PlyMapWriter::commit() {
  if (committed_) throw std::runtime_error(file_->path + ": committed twice");
  committed_ = true;
  auto& out = file_->out.stream();
  out.seekp(0);
  out << plyHeader(count_);
  file_->out.commit();
}

void writePly(const std::string& path, const std::vector<MapPoint>& points) {
  AtomicOfstream file(path, true);
  file.stream() << plyHeader(points.size());
  writeVertices(file.stream(), points);
  file.commit();
}

namespace {

struct PlyProperty {
  std::string name;
  std::string type;
};

std::size_t plyTypeSize(const std::string& t, const std::string& path) {
  static const std::map<std::string, std::size_t> sizes = {
      {"char", 1},  {"uchar", 1},  {"int8", 1},   {"uint8", 1},  {"short", 2},  {"ushort", 2},
      {"int16", 2}, {"uint16", 2}, {"int", 4},    {"uint", 4},   {"int32", 4},  {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(t);
  if (it == sizes.end()) throw InputError(path + ": unsupported PLY property type '" + t + "'");
  return it->second;
}

double readBinaryValue(const char* p, const std::string& t) {
  if (t == "float" || t == "float32") { float v; std::memcpy(&v, p, 4); return v; }
  if (t == "double" || t == "float64") { double v; std::memcpy(&v, p, 8); return v; }
  if (t == "uchar" || t == "uint8") return static_cast<unsigned char>(*p);
  if (t == "char" || t == "int8") return static_cast<signed char>(*p);
  if (t == "short" || t == "int16") { std::int16_t v; std::memcpy(&v, p, 2); return v; }
  if (t == "ushort" || t == "uint16") { std::uint16_t v; std::memcpy(&v, p, 2); return v; }
  if (t == "int" || t == "int32") { std::int32_t v; std::memcpy(&v, p, 4); return v; }
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

}  // namespace

struct PlyVertexReader::State {
  std::string path;
  std::ifstream in;
  std::string format;
  std::size_t count = 0, next = 0;
  std::vector<PlyProperty> props;
  std::vector<std::size_t> offsets;
  std::size_t stride = 0;
  int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, ir = -1, ig = -1, ib = -1;
  int iobs = -1, ispread = -1, iframes = -1;
  std::vector<double> values;
  std::vector<char> rows;
};

PlyVertexReader::PlyVertexReader(const std::string& path) : s_(std::make_unique<State>()) {
  State& s = *s_;
  s.path = path;
  s.in.open(path, std::ios::binary);
  if (!s.in) throw InputError(path + ": cannot open PLY file");
  std::string line;
  if (!std::getline(s.in, line) || line.rfind("ply", 0) != 0)
    throw InputError(path + ": not a PLY file (no 'ply' magic)");
  bool in_vertex = false, seen_vertex = false;
  while (std::getline(s.in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ss(line);
    std::string word;
    ss >> word;
    if (word == "format") {
      ss >> s.format;
    } else if (word == "element") {
      std::string name;
      std::size_t count = 0;
      ss >> name >> count;
      if (seen_vertex && name != "vertex") break;  // later elements (faces) are not read
      in_vertex = name == "vertex";
      if (in_vertex) {
        seen_vertex = true;
        s.count = count;
      }
    } else if (word == "property" && in_vertex) {
      PlyProperty p;
      ss >> p.type;
      if (p.type == "list") throw InputError(path + ": list properties on vertices unsupported");
      ss >> p.name;
      s.props.push_back(p);
    } else if (word == "end_header") {
      break;
    }
  }
  if (line.rfind("end_header", 0) != 0) {
    // Header ended early at a non-vertex element: skip to end_header.
    while (std::getline(s.in, line) && line.rfind("end_header", 0) != 0) {}
  }
  if (!seen_vertex) throw InputError(path + ": PLY has no vertex element");
  if (s.format != "binary_little_endian" && s.format != "ascii")
    throw InputError(path + ": unsupported PLY format '" + s.format + "'");
  auto find = [&](const char* n) {
    for (std::size_t i = 0; i < s.props.size(); ++i)
      if (s.props[i].name == n) return static_cast<int>(i);
    return -1;
  };
  s.ix = find("x"), s.iy = find("y"), s.iz = find("z");
  if (s.ix < 0 || s.iy < 0 || s.iz < 0) throw InputError(path + ": PLY vertices lack x, y, z");
  s.inx = find("nx"), s.iny = find("ny"), s.inz = find("nz");
  s.ir = find("red"), s.ig = find("green"), s.ib = find("blue");
  s.iobs = find("observations"), s.ispread = find("spread"), s.iframes = find("frames");
  s.values.resize(s.props.size());
  for (const auto& p : s.props) {
    s.offsets.push_back(s.stride);
    s.stride += plyTypeSize(p.type, path);
  }
  if (s.format == "binary_little_endian") {
    // A count the file cannot hold is a truncated or corrupt file (not an allocation to try).
    const std::streamoff header = s.in.tellg();
    s.in.seekg(0, std::ios::end);
    const std::streamoff size = s.in.tellg();
    s.in.seekg(header);
    if (header < 0 || size < header || double(s.count) * double(s.stride) > double(size - header))
      throw InputError(path + ": truncated: the header says " + std::to_string(s.count) + " vertices, the file holds " +
                       std::to_string(s.stride > 0 && size >= header ? std::size_t(size - header) / s.stride : 0));
  }
}

PlyVertexReader::~PlyVertexReader() = default;

std::size_t PlyVertexReader::size() const { return s_->count; }
std::size_t PlyVertexReader::position() const { return s_->next; }

PlyVertexReader::Mark PlyVertexReader::mark() { return {std::streamoff(s_->in.tellg()), s_->next}; }

void PlyVertexReader::seek(const Mark& m) {
  s_->in.clear();
  s_->in.seekg(m.offset);
  s_->next = m.vertex;
}

std::size_t PlyVertexReader::read(std::size_t max, std::vector<MapPoint>* out) {
  State& s = *s_;
  out->clear();
  const std::size_t n = std::min(max, s.count - s.next);
  out->resize(n);
  auto fill = [&](MapPoint& p) {
    const auto& v = s.values;
    p.position = Eigen::Vector3f(v[s.ix], v[s.iy], v[s.iz]);
    if (!p.position.allFinite())
      throw InputError(s.path + ": PLY has non-finite coordinates (vertex " + std::to_string(s.next) + ")");
    if (s.inx >= 0 && s.iny >= 0 && s.inz >= 0) p.normal = Eigen::Vector3f(v[s.inx], v[s.iny], v[s.inz]);
    if (s.ir >= 0 && s.ig >= 0 && s.ib >= 0) p.rgb = {std::uint8_t(v[s.ir]), std::uint8_t(v[s.ig]), std::uint8_t(v[s.ib])};
    p.observations = s.iobs >= 0 ? std::uint32_t(std::clamp(v[s.iobs], 1.0, 4294967295.0)) : 1;
    if (s.ispread >= 0) p.spread_m = float(v[s.ispread]);
    if (s.iframes >= 0) p.frames = std::uint32_t(std::clamp(v[s.iframes], 0.0, 4294967295.0));
  };
  if (s.format == "binary_little_endian") {
    s.rows.resize(n * s.stride);
    if (!s.in.read(s.rows.data(), static_cast<std::streamsize>(s.rows.size()))) {
      const std::size_t got = std::size_t(s.in.gcount()) / std::max<std::size_t>(1, s.stride);
      throw InputError(s.path + ": truncated at vertex " + std::to_string(s.next + got) + " of " +
                       std::to_string(s.count));
    }
    for (std::size_t j = 0; j < n; ++j, ++s.next) {
      const char* row = s.rows.data() + j * s.stride;
      for (std::size_t k = 0; k < s.props.size(); ++k) s.values[k] = readBinaryValue(row + s.offsets[k], s.props[k].type);
      fill((*out)[j]);
    }
  } else {
    for (std::size_t j = 0; j < n; ++j, ++s.next) {
      for (auto& v : s.values)
        if (!(s.in >> v)) throw InputError(s.path + ": truncated at vertex " + std::to_string(s.next));
      fill((*out)[j]);
    }
  }
  return n;
}

std::vector<MapPoint> readPly(const std::string& path) {
  PlyVertexReader reader(path);
  std::vector<MapPoint> points, block;
  points.reserve(reader.size());
  while (reader.read(std::size_t{1} << 18, &block) > 0) points.insert(points.end(), block.begin(), block.end());
  return points;
}

}  // namespace scanbench
