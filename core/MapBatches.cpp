#include "core/MapBatches.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <tuple>
#include <stdexcept>

namespace scanbench {

bool MapBatchOptions::IsValid(std::string* error) const {
  if (batch_points >= 1 && cell_m > 0 && context_m >= 0 && max_deferrals >= 0) return true;
  if (error) *error = "change batches: batch_points >= 1, cell_m > 0, context_m >= 0 and max_deferrals >= 0 required";
  return false;
}

MapBatcher::MapBatcher(const MapBatchOptions& options, Detect detect, Done done)
    : o_(options), detect_(std::move(detect)), done_(std::move(done)) {
  std::string error;
  if (!o_.IsValid(&error)) throw std::invalid_argument(error);
  ring_ = std::max<std::int64_t>(1, std::int64_t(std::ceil(o_.context_m / o_.cell_m)));
}

MapBatcher::Key MapBatcher::keyOf(const Eigen::Vector3f& p) const {
  return {std::int64_t(std::floor(double(p.x()) / o_.cell_m)), std::int64_t(std::floor(double(p.y()) / o_.cell_m))};
}

Eigen::AlignedBox2d MapBatcher::rectOf(const Key& k) const {
  const Eigen::Vector2d lo(double(k.first) * o_.cell_m, double(k.second) * o_.cell_m);
  return {lo, lo + Eigen::Vector2d::Constant(o_.cell_m)};
}

bool MapBatcher::ready(const Key& k) const {
  if (finished_) return true;
  if (origins_.empty()) return false;
  const Eigen::AlignedBox2d r = rectOf(k);
  const double limit = limit_m_ + o_.context_m;
  for (const Eigen::Vector3d& o : origins_)
    if (r.squaredExteriorDistance(o.head<2>()) <= limit * limit) return false;
  return true;
}

void MapBatcher::add(const std::vector<MapPoint>& points) {
  if (finished_) throw std::logic_error("MapBatcher::add after finish");
  // Each cell grown once, to its size (no doubling slack on a batch's points).
  std::map<Key, std::size_t> counts;
  for (const MapPoint& p : points) ++counts[keyOf(p.position)];
  for (const auto& [k, n] : counts) {
    auto& w = cells_[k].waiting;
    w.reserve(w.size() + n);
  }
  for (const MapPoint& p : points) cells_[keyOf(p.position)].waiting.push_back(p);
  held_ += points.size();
  peak_held_ = std::max(peak_held_, held_);
}

void MapBatcher::advance(const std::vector<Eigen::Vector3d>& origins, double limit_m) {
  origins_ = origins;
  limit_m_ = limit_m;
  std::vector<Key> core;
  std::size_t fresh = 0;  // points put back wait for a batch of new ones
  for (const auto& [k, c] : cells_)
    if (!c.waiting.empty() && ready(k)) {
      core.push_back(k);
      if (!c.requeued) fresh += c.waiting.size();
    }
  if (!core.empty() && fresh >= o_.batch_points) run(core);
}

void MapBatcher::finish() {
  if (finished_) return;
  finished_ = true;
  std::vector<Key> core;
  for (const auto& [k, c] : cells_)
    if (!c.waiting.empty()) core.push_back(k);
  if (!core.empty()) run(core);
  cells_.clear();
  held_ = 0;
}

void MapBatcher::run(const std::vector<Key>& core) {
  MapBatch batch;
  const std::set<Key> in_core(core.begin(), core.end());
  // Context: the points of the cells around within context_m of one of the batch's cells.
  std::set<Key> around;
  for (const Key& k : core)
    for (std::int64_t dx = -ring_; dx <= ring_; ++dx)
      for (std::int64_t dy = -ring_; dy <= ring_; ++dy) {
        const Key n{k.first + dx, k.second + dy};
        if (!in_core.count(n) && cells_.count(n)) around.insert(n);
      }
  std::size_t total = 0;  // at most: no doubling slack on a batch's points
  for (const Key& k : core) total += cells_.at(k).waiting.size() + cells_.at(k).compared.size();
  for (const Key& n : around) total += cells_.at(n).waiting.size() + cells_.at(n).compared.size();
  batch.run.reserve(total);
  std::vector<std::size_t> starts;  // where each core cell's points begin in batch.run
  for (const Key& k : core) {
    Cell& c = cells_.at(k);
    starts.push_back(batch.run.size());
    batch.run.insert(batch.run.end(), c.waiting.begin(), c.waiting.end());
    c.waiting = {};
  }
  batch.own = batch.run.size();
  // A cell compared before and come back to (a reopened tile) has its earlier points as context.
  for (const Key& k : core) {
    const Cell& c = cells_.at(k);
    batch.run.insert(batch.run.end(), c.compared.begin(), c.compared.end());
  }
  const double c2 = o_.context_m * o_.context_m;
  for (const Key& n : around) {
    std::vector<Eigen::AlignedBox2d> near;
    for (std::int64_t dx = -ring_; dx <= ring_; ++dx)
      for (std::int64_t dy = -ring_; dy <= ring_; ++dy)
        if (in_core.count({n.first + dx, n.second + dy})) near.push_back(rectOf({n.first + dx, n.second + dy}));
    const Cell& c = cells_.at(n);
    for (const auto* list : {&c.compared, &c.waiting})
      for (const MapPoint& p : *list) {
        const Eigen::Vector2d q = p.position.head<2>().cast<double>();
        for (const auto& r : near)
          if (r.squaredExteriorDistance(q) <= c2) {
            batch.run.push_back(p);
            break;
          }
      }
  }
  for (const MapPoint& p : batch.run) batch.box.extend(p.position.head<2>().cast<double>());
  const std::vector<Detection> found = detect_(batch);
  // A detection is the batch's whose own point is the nearest run point to its centre: each run
  // point is one batch's own, and the nearest lies within the context of that batch wherever the
  // centre is within half the context of the run (material gone lies on the map's surface
  // within max_distance of the run's).
  // Ties go to the lowest position, so that two batches tie the same way.
  auto before = [](const Eigen::Vector3f& a, const Eigen::Vector3f& b) {
    return std::tie(a.x(), a.y(), a.z()) < std::tie(b.x(), b.y(), b.z());
  };
  std::vector<std::size_t> owner(found.size());
  for (std::size_t j = 0; j < found.size(); ++j) {
    const Eigen::Vector3f c = found[j].position.cast<float>();
    std::size_t best = 0;
    float best_d2 = std::numeric_limits<float>::infinity();
    for (std::size_t i = 0; i < batch.run.size(); ++i) {
      const float d2 = (batch.run[i].position - c).squaredNorm();
      if (d2 < best_d2 || (d2 == best_d2 && before(batch.run[i].position, batch.run[best].position)))
        best_d2 = d2, best = i;
    }
    owner[j] = best;
  }
  // A detection that reaches the context's edge may go on beyond it, unseen: the batch's cells
  // it lies in (and its owner's) are put back, to be searched again with the next batch, which
  // then has this batch's other cells as context and sees it whole. Each cell at most
  // max_deferrals times; the last batch has all there is.
  std::vector<bool> at_edge(found.size());
  std::set<Key> again;
  for (std::size_t j = 0; j < found.size(); ++j) {
    at_edge[j] = reachesEdge(found[j], in_core);
    if (!at_edge[j] || finished_) continue;
    std::set<Key> mine;
    for (const Eigen::Vector3f& m : found[j].members)
      if (in_core.count(keyOf(m))) mine.insert(keyOf(m));
    if (owner[j] < batch.own) mine.insert(keyOf(batch.run[owner[j]].position));
    bool can = true;
    for (const Key& k : mine) can = can && cells_.at(k).deferrals < o_.max_deferrals;
    if (can) again.insert(mine.begin(), mine.end());
  }
  for (std::size_t j = 0; j < found.size(); ++j) {
    if (owner[j] >= batch.own || again.count(keyOf(batch.run[owner[j]].position))) continue;
    detections_.push_back(found[j]);
    if (at_edge[j]) ++truncated_;
  }
  batch.run.resize(batch.own);  // the context is done with
  held_ -= batch.own;
  // The cells put back wait again; those a later batch may take as context keep their points;
  // the rest go now.
  auto range = [&](std::size_t i) {
    const std::size_t end = i + 1 < core.size() ? starts[i + 1] : batch.own;
    return std::make_pair(batch.run.begin() + std::ptrdiff_t(starts[i]), batch.run.begin() + std::ptrdiff_t(end));
  };
  for (std::size_t i = 0; i < core.size(); ++i) {
    Cell& c = cells_.at(core[i]);
    c.requeued = again.count(core[i]) > 0;
    if (!c.requeued) continue;
    const auto [from, to] = range(i);
    c.waiting.assign(from, to);
    ++c.deferrals;
    held_ += std::size_t(to - from);
    ++deferred_cells_, deferred_points_ += std::size_t(to - from);
  }
  std::vector<MapPoint> kept;  // the batch's own points less those put back
  if (!again.empty()) kept.reserve(batch.own);
  for (std::size_t i = 0; i < core.size(); ++i) {
    if (again.count(core[i])) continue;
    const auto [from, to] = range(i);
    if (!again.empty()) kept.insert(kept.end(), from, to);
    if (finished_ || !neededLater(core[i])) continue;
    Cell& c = cells_.at(core[i]);
    c.compared.insert(c.compared.end(), from, to);
    held_ += std::size_t(to - from);
  }
  if (!again.empty()) batch.run = std::move(kept);
  peak_held_ = std::max(peak_held_, held_);
  if (done_) done_(batch.run, found);
  ++batches_;
  release();
}

bool MapBatcher::reachesEdge(const Detection& d, const std::set<Key>& core) const {
  // A member within a few centimetres of the context's edge: the detection may go on beyond it.
  const double edge = std::max(0.0, o_.context_m - kEdgeMargin_m);
  for (const Eigen::Vector3f& m : d.members)
    if (distanceToCore(m, core) > edge) return true;
  return false;
}

double MapBatcher::distanceToCore(const Eigen::Vector3f& p, const std::set<Key>& core) const {
  const Key k = keyOf(p);
  const Eigen::Vector2d q = p.head<2>().cast<double>();
  double best = std::numeric_limits<double>::infinity();
  for (std::int64_t dx = -ring_; dx <= ring_; ++dx)
    for (std::int64_t dy = -ring_; dy <= ring_; ++dy) {
      const Key n{k.first + dx, k.second + dy};
      if (core.count(n)) best = std::min(best, std::sqrt(rectOf(n).squaredExteriorDistance(q)));
    }
  return best;
}

bool MapBatcher::neededLater(const Key& k) const {
  // Some cell around still to be compared (waiting), or still within a camera's reach.
  for (std::int64_t dx = -ring_; dx <= ring_; ++dx)
    for (std::int64_t dy = -ring_; dy <= ring_; ++dy) {
      const Key n{k.first + dx, k.second + dy};
      const auto it = cells_.find(n);
      if ((it != cells_.end() && !it->second.waiting.empty()) || !ready(n)) return true;
    }
  return false;
}

void MapBatcher::release() {
  // A compared cell is let go once no cell around it can be compared later.
  std::vector<Key> drop;
  for (const auto& [k, c] : cells_)
    if (c.waiting.empty() && !neededLater(k)) drop.push_back(k);
  for (const Key& k : drop) {
    held_ -= cells_.at(k).compared.size();
    cells_.erase(k);
  }
}

}  // namespace scanbench
