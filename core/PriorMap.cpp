#include "core/PriorMap.hpp"

#include "core/Error.hpp"

namespace scanbench {

namespace {

bool inside(const Eigen::AlignedBox2d& box, const MapPoint& p) {
  const double x = p.position.x(), y = p.position.y();
  return x >= box.min().x() && x <= box.max().x() && y >= box.min().y() && y <= box.max().y();
}

}  // namespace

void PriorMap::addBlock(const MapPoint* first, std::size_t n, const PlyVertexReader::Mark& mark) {
  Block b;
  b.mark = mark;
  b.count = n;
  for (const MapPoint* p = first; p != first + n; ++p) b.bounds.extend(p->position.head<2>().cast<double>());
  bounds_.extend(b.bounds);
  blocks_.push_back(b);
}

PriorMap::PriorMap(std::vector<MapPoint> points) : points_(std::move(points)) {
  for (std::size_t i = 0; i < points_.size(); i += kBlockPoints)
    addBlock(points_.data() + i, std::min(kBlockPoints, points_.size() - i), {0, i});
  size_ = points_.size();
}

PriorMap PriorMap::open(const std::string& path) {
  PriorMap m;
  m.path_ = path;
  m.file_ = std::make_unique<PlyVertexReader>(path);
  m.size_ = m.file_->size();
  if (m.size_ == 0) throw InputError(path + ": prior map has no points");
  std::vector<MapPoint> block;
  for (;;) {
    const PlyVertexReader::Mark mark = m.file_->mark();
    if (m.file_->read(kBlockPoints, &block) == 0) break;
    for (const MapPoint& p : block)
      if (p.normal.squaredNorm() < 0.5)
        throw InputError(path + ": prior map needs unit normals (nx, ny, nz) on every point");
    m.addBlock(block.data(), block.size(), mark);
  }
  return m;
}

PriorMap::~PriorMap() = default;
PriorMap::PriorMap(PriorMap&&) noexcept = default;
PriorMap& PriorMap::operator=(PriorMap&&) noexcept = default;

void PriorMap::readBlock(const Block& b, std::vector<MapPoint>* out) const {
  ++blocks_read_;
  if (!file_) {
    out->assign(points_.begin() + std::ptrdiff_t(b.mark.vertex), points_.begin() + std::ptrdiff_t(b.mark.vertex + b.count));
    return;
  }
  file_->seek(b.mark);
  if (file_->read(b.count, out) != b.count) throw InputError(path_ + ": changed while read (a block came short)");
}

std::vector<MapPoint> PriorMap::region(const Eigen::AlignedBox2d& box) const {
  std::vector<MapPoint> out, block;
  for (const Block& b : blocks_) {
    if (!b.bounds.intersects(box)) continue;
    const MapPoint* first = nullptr;
    if (file_) {
      readBlock(b, &block);
      first = block.data();
    } else {
      ++blocks_read_;
      first = points_.data() + b.mark.vertex;
    }
    for (const MapPoint* p = first; p != first + b.count; ++p)
      if (inside(box, *p)) out.push_back(*p);
  }
  return out;
}

void PriorMap::forEachBlock(const std::function<void(const std::vector<MapPoint>&)>& f) const {
  std::vector<MapPoint> block;
  for (const Block& b : blocks_) {
    readBlock(b, &block);
    f(block);
  }
}

}  // namespace scanbench
