#pragma once
/// A prior map read by region, so that localising a run in it and comparing the run with it
/// never needs a long track's map whole. Its points are indexed in blocks of consecutive points
/// (the file's order) by their (x, y) bounds; a region reads only the blocks that overlap it. A
/// map scanbench wrote comes tile by tile along the track, so a block covers a short stretch of
/// it; a PLY in any other order reads right, only more of it at a time.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/PointMap.hpp"

namespace scanbench {

class PriorMap {
 public:
  static constexpr std::size_t kBlockPoints = std::size_t{1} << 16;
  /// A map held in memory (one just built).
  explicit PriorMap(std::vector<MapPoint> points);
  /// A PLY read by region: one pass over it now indexes its blocks. Throws InputError naming the
  /// file on malformed input, on an empty map and on points without unit normals.
  static PriorMap open(const std::string& ply_path);
  ~PriorMap();
  PriorMap(PriorMap&&) noexcept;
  PriorMap& operator=(PriorMap&&) noexcept;

  std::size_t size() const { return size_; }
  /// (x, y) bounds of all points.
  const Eigen::AlignedBox2d& bounds() const { return bounds_; }
  /// The points whose (x, y) lie in `box` (edges included), in the map's order. Not for two
  /// threads at once (a file is read, blocks are counted).
  std::vector<MapPoint> region(const Eigen::AlignedBox2d& box) const;
  /// Every point, block by block in the map's order.
  void forEachBlock(const std::function<void(const std::vector<MapPoint>&)>& f) const;
  std::size_t blocks() const { return blocks_.size(); }
  /// Block `b`'s points (replacing `out`'s).
  void readBlock(std::size_t b, std::vector<MapPoint>* out) const { readBlock(blocks_.at(b), out); }
  /// The points when the map is held in memory; nullptr when it is read from a file.
  const std::vector<MapPoint>* heldPoints() const { return file_ ? nullptr : &points_; }
  /// Blocks read so far (by region(), forEachBlock() and readBlock(): a measure of how well the
  /// map's order suits regions).
  std::size_t blocksRead() const { return blocks_read_; }

 private:
  PriorMap() = default;
  struct Block {
    Eigen::AlignedBox2d bounds;
    PlyVertexReader::Mark mark;  ///< where it starts (vertex index in memory)
    std::size_t count = 0;
  };
  void readBlock(const Block& b, std::vector<MapPoint>* out) const;
  void addBlock(const MapPoint* first, std::size_t n, const PlyVertexReader::Mark& mark);
  std::vector<MapPoint> points_;
  std::unique_ptr<PlyVertexReader> file_;
  std::string path_;
  std::vector<Block> blocks_;
  std::size_t size_ = 0;
  Eigen::AlignedBox2d bounds_;
  mutable std::size_t blocks_read_ = 0;
};

}  // namespace scanbench
