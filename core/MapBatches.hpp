#pragma once
/// A run's finished map searched a batch at a time as it is built (changes against the prior,
/// a road's distresses): the finished points are grouped in (x, y) cells, and once the cells no
/// camera can reach any more hold enough points, they are searched as one batch. The run's
/// points around the batch come along as context (a cluster across the batch's edge, up to the
/// context's size, is seen whole), and a detection belongs to the batch whose own point is the
/// nearest run point to its centre. A detection that reaches the context's edge (longer than
/// the context: a crack of metres on a road) is not cut there: the batch's cells it lies in are
/// put back and searched again with the next batch, where it is seen whole. So a long run is
/// searched a stretch at a time, in memory of about a batch; a run smaller than a batch is
/// searched whole, as one batch.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "core/ChangeDetector.hpp"
#include "core/PointMap.hpp"

namespace scanbench {

struct MapBatchOptions {
  std::size_t batch_points = 2'000'000;  ///< the run's points a batch waits for (the last: the rest)
  double cell_m = 1.0;                   ///< (x, y) cells the run's points are grouped in
  /// The run's points this near a batch's cells join it as context: more than a detection's
  /// reach (clusters, fragments joined, material gone beside material added).
  double context_m = 0.5;
  /// A cell holding part of a detection that reaches the context's edge is searched again with
  /// the next batch, at most this many times (then the detection is kept as seen, `truncated`).
  int max_deferrals = 2;
  bool IsValid(std::string* error) const;
};

/// One batch for the detector: its own points, then the context's.
struct MapBatch {
  std::vector<MapPoint> run;
  std::size_t own = 0;          ///< the first `own` of `run` are the batch's
  Eigen::AlignedBox2d box;      ///< (x, y) bounds of `run`
};

class MapBatcher {
 public:
  /// `detect` searches a batch and returns what it found (the context's too);
  /// `done` is given each batch's own points and those detections, batch by batch.
  using Detect = std::function<std::vector<Detection>(const MapBatch&)>;
  using Done = std::function<void(const std::vector<MapPoint>& own, const std::vector<Detection>& found)>;
  MapBatcher(const MapBatchOptions& options, Detect detect, Done done = {});

  /// Finished points of the run (their final values, in the map's order).
  void add(const std::vector<MapPoint>& points);
  /// After each frame: a cell farther than `limit_m` + context in (x, y) from every one of
  /// `origins` has all its points (no camera can reach it); such cells are compared once they
  /// hold a batch's points between them.
  void advance(const std::vector<Eigen::Vector3d>& origins, double limit_m);
  /// Searches what is left as the last batch.
  void finish();

  /// The detections that are the batches' own, batch by batch.
  const std::vector<Detection>& detections() const { return detections_; }
  std::size_t batches() const { return batches_; }
  /// The most points held at once (waiting, or kept as a later batch's context).
  std::size_t peakHeldPoints() const { return peak_held_; }
  /// Detections kept with a point within 2 cm of their batch's context edge, once their cells
  /// had been put back max_deferrals times: they may reach beyond what the batch saw (and be
  /// reported by the next batch as well).
  std::size_t truncated() const { return truncated_; }
  /// Cells put back to be searched again with the next batch, and their points.
  std::size_t deferredCells() const { return deferred_cells_; }
  std::size_t deferredPoints() const { return deferred_points_; }

 private:
  using Key = std::pair<std::int64_t, std::int64_t>;
  struct Cell {
    std::vector<MapPoint> waiting;   ///< not compared yet
    std::vector<MapPoint> compared;  ///< kept as context for the cells around
    int deferrals = 0;               ///< times its points were put back for the next batch
    bool requeued = false;           ///< `waiting` holds points put back, not new ones
  };
  Key keyOf(const Eigen::Vector3f& p) const;
  Eigen::AlignedBox2d rectOf(const Key& k) const;
  bool ready(const Key& k) const;
  void run(const std::vector<Key>& core);
  bool neededLater(const Key& k) const;
  /// A member of `d` within kEdgeMargin_m of the context's outer edge.
  bool reachesEdge(const Detection& d, const std::set<Key>& core) const;
  /// (x, y) distance of `p` from the nearest of `core`'s cells (infinity beyond the ring).
  double distanceToCore(const Eigen::Vector3f& p, const std::set<Key>& core) const;
  static constexpr double kEdgeMargin_m = 0.02;
  void release();
  MapBatchOptions o_;
  Detect detect_;
  Done done_;
  std::int64_t ring_ = 1;  ///< cells within this many of a batch's may hold its context
  std::map<Key, Cell> cells_;
  std::vector<Eigen::Vector3d> origins_;
  double limit_m_ = 0.0;
  bool finished_ = false;
  std::size_t held_ = 0, peak_held_ = 0, batches_ = 0, truncated_ = 0;
  std::size_t deferred_cells_ = 0, deferred_points_ = 0;
  std::vector<Detection> detections_;
};

}  // namespace scanbench
