#pragma once
/// Maps as point sets with normals and color: a voxel accumulator that builds them from
/// registered frames, an immutable k-d-tree-indexed map for queries, and binary PLY I/O.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <ios>
#include <limits>
#include <memory>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "core/OrganizedCloud.hpp"

namespace scanbench {

struct MapPoint {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  std::array<std::uint8_t, 3> rgb{{0, 0, 0}};
  std::uint32_t observations = 0;  ///< points averaged into this one
  std::uint32_t frames = 0;        ///< ... from this many frames (one camera's each; 0: unknown)
  float spread_m = 0.0f;           ///< std of those points along the normal (0: unknown)
};

/// Averages registered points into voxels (position, normal, color, count), held in square
/// tiles of the map's (x, y). A long run need not keep every voxel open: finishOutOfReach()
/// turns the tiles no camera can reach any more into their final points (40 bytes a voxel
/// instead of about 170 for an open one), so a survey's memory grows with its map's points,
/// not with its open sums.
class VoxelAccumulator {
 public:
  /// Tiles `tile_m` across, rounded to whole voxels.
  explicit VoxelAccumulator(double voxel_m, double tile_m = 0.5);
  /// Adds every `stride`-th pixel of `cloud` that has a normal, placed by `T_map_cam`, whose
  /// map-frame x lies in [x_range.first, x_range.second). Each call is one frame.
  void integrate(const OrganizedCloud& cloud, const Eigen::Isometry3d& T_map_cam, int stride,
                 std::pair<double, double> x_range = {-std::numeric_limits<double>::infinity(),
                                                      std::numeric_limits<double>::infinity()});
  /// Finishes every open tile farther in (x, y) from each of `origins` (the cameras' positions
  /// now) than any point so far lay from the camera that saw it, plus `margin_m`: such a tile
  /// is behind the cart. Its voxels become points, tile by tile in key order, each tile's in
  /// voxel key order. Returns the number of voxels finished.
  std::size_t finishOutOfReach(const std::vector<Eigen::Vector3d>& origins, double margin_m = 1.0);
  /// One point per voxel: the finished tiles' in the order they were finished, then the open
  /// voxels ordered by voxel key (deterministic; with nothing finished, all in key order).
  std::vector<MapPoint> points(std::uint32_t min_observations = 1) const;
  /// The same points, the finished ones moved out (no second copy of a long run's map); the
  /// accumulator is empty after.
  std::vector<MapPoint> takePoints(std::uint32_t min_observations = 1);
  /// The points of the tiles finished since the last call, moved out (a caller that streams
  /// the map writes them, then the rest from takePoints()).
  std::vector<MapPoint> takeFinished();
  std::size_t size() const { return finished_.size() + open_voxels_; }
  std::size_t openVoxels() const { return open_voxels_; }
  /// Voxels opened in a tile already finished (the cart came back): at most this many voxels
  /// have a second point in the map, each averaging only its own pass's points.
  std::size_t reopenedVoxels() const { return reopened_voxels_; }
  double voxelSize() const { return voxel_m_; }
  double tileSize() const { return tile_m_; }
  /// The farthest in (x, y) any point so far lay from the camera that saw it.
  double reach() const { return reach_m_; }

 private:
  struct Sum {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
    /// Second moments of the positions about the voxel's corner (xx xy xz yy yz zz), for the
    /// spread along the final normal.
    std::array<float, 6> moments{};
    std::array<float, 3> offsets{};  ///< sum of the positions about the corner
    std::uint32_t count = 0;
    std::uint32_t frames = 0;      ///< integrate() calls that added to it
    std::uint32_t last_frame = 0;  ///< the latest of them (frames_ then)
  };
  struct Tile {
    std::unordered_map<std::uint64_t, Sum> voxels;
    bool reopened = false;  ///< finished once before
  };
  static MapPoint toPoint(const Sum& s);
  /// Sorts `sums` by voxel key and appends their points to `out`.
  static void appendInKeyOrder(std::vector<std::pair<std::uint64_t, const Sum*>>* sums, std::vector<MapPoint>* out);
  /// The open voxels' points (at least `min_observations`) in voxel key order, appended.
  void appendOpen(std::uint32_t min_observations, std::vector<MapPoint>* out) const;
  double voxel_m_;
  std::int64_t tile_voxels_;  ///< a tile's side in voxels
  double tile_m_;
  std::uint32_t frames_ = 0;  ///< integrate() calls so far
  double reach_m_ = 0.0;      ///< farthest (x, y) distance of a point from its camera
  std::unordered_map<std::uint64_t, Tile> tiles_;
  std::unordered_set<std::uint64_t> finished_tiles_;
  std::vector<MapPoint> finished_;
  std::size_t open_voxels_ = 0, reopened_voxels_ = 0;
};

/// Immutable map with nearest-neighbour queries (nanoflann k-d tree).
class PointMap {
 public:
  explicit PointMap(std::vector<MapPoint> points);
  ~PointMap();
  PointMap(PointMap&&) noexcept;
  PointMap& operator=(PointMap&&) noexcept;

  /// Nearest map point within `max_distance_m`; false if none.
  bool nearest(const Eigen::Vector3d& query, double max_distance_m, std::size_t* index,
               double* squared_distance) const;
  /// Indices of the map points within `radius_m` of `query`, in `out` (cleared first), in the
  /// tree's own order (the same for the same map and query).
  void within(const Eigen::Vector3d& query, double radius_m, std::vector<std::size_t>* out) const;
  std::size_t size() const { return points_.size(); }
  Eigen::Vector3d point(std::size_t i) const { return points_[i].position.cast<double>(); }
  Eigen::Vector3d normal(std::size_t i) const { return points_[i].normal.cast<double>(); }
  const std::vector<MapPoint>& points() const { return points_; }

 private:
  struct Index;
  std::vector<MapPoint> points_;
  std::unique_ptr<Index> index_;
};

/// Binary little-endian PLY: x y z nx ny nz (float), red green blue (uchar), observations
/// (uint), spread (float, metres) and frames (uint): scalar fields in CloudCompare. Written
/// atomically.
void writePly(const std::string& path, const std::vector<MapPoint>& points);

/// The same PLY written as its points come (a long run's map never held whole): the header's
/// vertex count is filled in on commit() (a comment pads the header to one length), and the
/// file lands at `path` only then; destroyed without commit(), nothing is left.
class PlyMapWriter {
 public:
  explicit PlyMapWriter(const std::string& path);
  ~PlyMapWriter();
  PlyMapWriter(const PlyMapWriter&) = delete;
  PlyMapWriter& operator=(const PlyMapWriter&) = delete;
  /// Throws std::runtime_error on a failed write, or after commit().
  void append(const std::vector<MapPoint>& points);
  std::size_t size() const { return count_; }
  void commit();

 private:
  struct File;
  std::unique_ptr<File> file_;
  std::size_t count_ = 0;
  bool committed_ = false;
};
/// Reads a PLY's vertices in their order, a block at a time, so that a long run's map need not
/// be held whole. The header is read on construction; throws InputError naming the file on
/// malformed input (also on read: truncation, non-finite coordinates).
class PlyVertexReader {
 public:
  explicit PlyVertexReader(const std::string& path);
  ~PlyVertexReader();
  PlyVertexReader(const PlyVertexReader&) = delete;
  PlyVertexReader& operator=(const PlyVertexReader&) = delete;
  std::size_t size() const;      ///< vertices in the file
  std::size_t position() const;  ///< the next vertex read
  /// The next `max` vertices or the rest, into `out` (replaced). Returns how many.
  std::size_t read(std::size_t max, std::vector<MapPoint>* out);
  /// A place in the file to come back to with seek().
  struct Mark {
    std::streamoff offset = 0;
    std::size_t vertex = 0;
  };
  Mark mark();
  void seek(const Mark& m);

 private:
  struct State;
  std::unique_ptr<State> s_;
};

/// Reads a PLY with at least x y z (float or double, binary or ASCII); normals, colors,
/// observations, spread and frames when present. Throws InputError naming the file on malformed input.
std::vector<MapPoint> readPly(const std::string& path);

}  // namespace scanbench
