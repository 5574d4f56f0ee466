#include "core/RoadDistress.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "core/DisjointSets.hpp"

namespace scanbench {

bool RoadDistressOptions::IsValid(std::string* error) const {
  std::string e;
  if (!(cell_m > 0 && cell_m <= 0.05)) e = "cell_m must be in (0, 0.05]";
  else if (!(block_m >= 4 * cell_m)) e = "block_m must be at least 4 cells";
  else if (!(smoothing_m >= cell_m && smoothing_m <= 1.0)) e = "smoothing_m must be in [cell_m, 1]";
  else if (reference_blocks < 1) e = "reference_blocks must be >= 1";
  else if (!(min_depth_m > 0 && min_raise_m > 0)) e = "min_depth_m and min_raise_m must be > 0";
  else if (!(link_m >= 0 && stone_link_m >= 0)) e = "link distances must be >= 0";
  else if (min_cells < 1 || min_piece_cells < 1 || gravel_min_stones < 1) e = "min_cells, min_piece_cells and gravel_min_stones must be >= 1";
  else if (!(pothole_min_area_m2 >= 0 && pothole_min_fill >= 0 && pothole_max_elongation >= 1 && crack_min_length_m >= 0 &&
             crack_link_m >= 0 && alligator_min_width_m > 0 && min_observation_fraction >= 0 && min_observation_fraction <= 1))
    e = "pothole and crack shape limits out of range";
  if (!e.empty() && error) *error = e;
  return e.empty();
}

namespace {

float median(std::vector<float>& v) {
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  return v[h];
}

/// Shape of a set of cells: centroid, principal axis, extents along and across it.
struct CellShape {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  Eigen::Vector2d axis = Eigen::Vector2d::UnitX();
  double length = 0, width = 0;
};

CellShape shapeOf(const std::vector<Eigen::Vector2d>& xy, double cell) {
  CellShape s;
  for (const auto& p : xy) s.centroid += p;
  s.centroid /= double(xy.size());
  Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
  for (const auto& p : xy) C += (p - s.centroid) * (p - s.centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(C);
  s.axis = eig.eigenvectors().col(1);
  const Eigen::Vector2d across(-s.axis.y(), s.axis.x());
  double lo = 1e9, hi = -1e9, lo2 = 1e9, hi2 = -1e9;
  for (const auto& p : xy) {
    const double u = (p - s.centroid).dot(s.axis), v = (p - s.centroid).dot(across);
    lo = std::min(lo, u), hi = std::max(hi, u), lo2 = std::min(lo2, v), hi2 = std::max(hi2, v);
  }
  s.length = hi - lo + cell;
  s.width = hi2 - lo2 + cell;
  return s;
}

}  // namespace

std::vector<Detection> detectRoadDistress(const std::vector<MapPoint>& map, const Eigen::Vector3d& plane,
                                          const RoadDistressOptions& o, RoadDistressStats* stats) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("road distress: " + error);
  std::vector<Detection> detections;
  if (stats) *stats = {};
  if (map.empty()) return detections;
  const double a = plane(0), b = plane(1), c = plane(2);

  // Height grid: the mean elevation above the plane of the map points in each cell.
  Eigen::Vector2f lo(std::numeric_limits<float>::max(), std::numeric_limits<float>::max()), hi = -lo;
  for (const auto& p : map) lo = lo.cwiseMin(p.position.head<2>()), hi = hi.cwiseMax(p.position.head<2>());
  const double cell = o.cell_m;
  // Cells on the voxel grid of the map (multiples of the cell), so that a voxel's point falls in
  // its own cell when the two sizes agree; and the reference surface's blocks on a grid of
  // their own size, so that a place has the same blocks in any part of the map (a long run's
  // map is searched a batch at a time).
  const int bc = std::max(1, int(std::lround(o.block_m / cell)));
  lo = (lo.cast<double>() / (bc * cell)).array().floor().matrix().cast<float>() * float(bc * cell);
  const int nx = int(std::floor((hi.x() - lo.x()) / cell)) + 1, ny = int(std::floor((hi.y() - lo.y()) / cell)) + 1;
  cv::Mat sum(ny, nx, CV_32F, cv::Scalar(0)), count(ny, nx, CV_32S, cv::Scalar(0)),
      observations(ny, nx, CV_32S, cv::Scalar(0));
  for (const auto& p : map) {
    const int i = int((p.position.x() - lo.x()) / cell), j = int((p.position.y() - lo.y()) / cell);
    sum.at<float>(j, i) += float(p.position.z() - (a + b * p.position.x() + c * p.position.y()));
    ++count.at<int>(j, i);
    observations.at<int>(j, i) += int(p.observations);
  }
  // Cells seen in few frames (the ends of the run, the edges of the view) are noisier: left out.
  {
    std::vector<int> seen;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (count.at<int>(j, i) > 0) seen.push_back(observations.at<int>(j, i));
    const std::size_t h = seen.size() / 2;
    std::nth_element(seen.begin(), seen.begin() + h, seen.end());
    const double min_seen = o.min_observation_fraction * seen[h];
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (count.at<int>(j, i) > 0 && observations.at<int>(j, i) < min_seen) count.at<int>(j, i) = 0;
  }
  auto cellCentre = [&](int i, int j) {
    return Eigen::Vector2d(lo.x() + (i + 0.5) * cell, lo.y() + (j + 0.5) * cell);
  };

  // Reference surface: the median of each block, then the median of the blocks around each
  // (a window wider than twice a pothole, so a pothole's blocks stay the minority).
  const int bx = (nx + bc - 1) / bc, by = (ny + bc - 1) / bc;
  std::vector<float> block(std::size_t(bx) * by, std::nanf(""));
  {
    std::vector<float> v;
    for (int J = 0; J < by; ++J)
      for (int I = 0; I < bx; ++I) {
        v.clear();
        for (int j = J * bc; j < std::min(ny, (J + 1) * bc); ++j)
          for (int i = I * bc; i < std::min(nx, (I + 1) * bc); ++i)
            if (const int n = count.at<int>(j, i); n > 0) v.push_back(sum.at<float>(j, i) / n);
        if (v.size() * 4 >= std::size_t(bc) * bc) block[std::size_t(J) * bx + I] = median(v);
      }
  }
  std::vector<float> reference(block.size(), std::nanf(""));
  {
    std::vector<float> v;
    const int r = o.reference_blocks;
    for (int J = 0; J < by; ++J)
      for (int I = 0; I < bx; ++I) {
        v.clear();
        for (int j = std::max(0, J - r); j <= std::min(by - 1, J + r); ++j)
          for (int i = std::max(0, I - r); i <= std::min(bx - 1, I + r); ++i)
            if (const float m = block[std::size_t(j) * bx + i]; !std::isnan(m)) v.push_back(m);
        if (!v.empty()) reference[std::size_t(J) * bx + I] = median(v);
      }
  }
  // Bilinear between block centres (clamped at the edges; a missing neighbour takes the nearest).
  auto referenceAt = [&](int i, int j) {
    const double u = std::clamp((i + 0.5) / bc - 0.5, 0.0, double(bx - 1));
    const double w = std::clamp((j + 0.5) / bc - 0.5, 0.0, double(by - 1));
    const int I = std::min(int(u), std::max(0, bx - 2)), J = std::min(int(w), std::max(0, by - 2));
    const double fu = bx > 1 ? u - I : 0, fw = by > 1 ? w - J : 0;
    double acc = 0, wsum = 0;
    for (int dj = 0; dj < 2; ++dj)
      for (int di = 0; di < 2; ++di) {
        const int ii = std::min(bx - 1, I + di), jj = std::min(by - 1, J + dj);
        const float m = reference[std::size_t(jj) * bx + ii];
        const double wt = (di ? fu : 1 - fu) * (dj ? fw : 1 - fw);
        if (!std::isnan(m) && wt > 0) acc += wt * m, wsum += wt;
      }
    return wsum > 0 ? acc / wsum : std::nan("");
  };

  // The height grid and the coarse reference as images.
  cv::Mat height(ny, nx, CV_32F, cv::Scalar(0)), valid(ny, nx, CV_32F, cv::Scalar(0)), coarse(ny, nx, CV_32F);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const double ref = referenceAt(i, j);
      coarse.at<float>(j, i) = std::isnan(ref) ? 0.f : float(ref);
      if (const int n = count.at<int>(j, i); n > 0 && !std::isnan(ref)) {
        height.at<float>(j, i) = sum.at<float>(j, i) / n;
        valid.at<float>(j, i) = 1.f;
      }
    }
  // Refined reference: a Gaussian mean of the cells that sit near the current reference
  // (normalised convolution), so that it follows the road's own unevenness at the scale of
  // `smoothing_m` while sunk and raised cells do not pull it; twice, from the coarse one.
  cv::Mat reference_img = coarse.clone();
  {
    const double sigma = o.smoothing_m / cell;
    const int k = 2 * int(std::ceil(3 * sigma)) + 1;
    for (double limit : {2 * o.min_depth_m, o.min_depth_m}) {
      cv::Mat w(ny, nx, CV_32F, cv::Scalar(0)), wz(ny, nx, CV_32F, cv::Scalar(0));
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i)
          if (valid.at<float>(j, i) > 0 &&
              std::abs(height.at<float>(j, i) - reference_img.at<float>(j, i)) < std::max(limit, o.min_raise_m)) {
            w.at<float>(j, i) = 1.f;
            // About the coarse reference: what is smoothed is small, and the fall-back exact.
            wz.at<float>(j, i) = height.at<float>(j, i) - coarse.at<float>(j, i);
          }
      cv::GaussianBlur(w, w, {k, k}, sigma, sigma, cv::BORDER_CONSTANT);
      cv::GaussianBlur(wz, wz, {k, k}, sigma, sigma, cv::BORDER_CONSTANT);
      for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i) {
          const float wt = w.at<float>(j, i);
          // Deep inside a wide sunk area few cells are left: the coarse reference holds there.
          reference_img.at<float>(j, i) = coarse.at<float>(j, i) + (wt > 0.05f ? wz.at<float>(j, i) / wt : 0.f);
        }
    }
  }

  // Cells against the reference.
  cv::Mat dz(ny, nx, CV_32F, cv::Scalar(std::nanf(""))), sunk(ny, nx, CV_8U, cv::Scalar(0)),
      raised(ny, nx, CV_8U, cv::Scalar(0));
  RoadDistressStats st;
  double sq = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      if (valid.at<float>(j, i) == 0) continue;
      const double d = height.at<float>(j, i) - reference_img.at<float>(j, i);
      dz.at<float>(j, i) = float(d);
      ++st.cells;
      sq += d * d;
      if (d < -o.min_depth_m) sunk.at<std::uint8_t>(j, i) = 1, ++st.sunk_cells;
      if (d > o.min_raise_m) raised.at<std::uint8_t>(j, i) = 1, ++st.raised_cells;
    }
  st.residual_rms_m = st.cells ? std::sqrt(sq / double(st.cells)) : 0.0;

  // Components of a mask linked over `link` (a dilation joins them; only the mask's own cells count).
  auto components = [&](const cv::Mat& mask, double link, std::vector<std::vector<cv::Point>>* out) {
    cv::Mat joined;  // a new image: the mask itself stays as it is
    const int k = int(std::ceil(link / cell));
    if (k > 0) cv::dilate(mask, joined, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * k + 1, 2 * k + 1}));
    else joined = mask;
    cv::Mat labels;
    const int n = cv::connectedComponents(joined, labels, 8, CV_32S);
    out->assign(std::max(0, n - 1), {});
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (mask.at<std::uint8_t>(j, i)) (*out)[labels.at<int>(j, i) - 1].push_back({i, j});
  };
  auto surfaceZ = [&](const Eigen::Vector2d& xy, int i, int j) {
    i = std::clamp(i, 0, nx - 1), j = std::clamp(j, 0, ny - 1);
    return a + b * xy.x() + c * xy.y() + reference_img.at<float>(j, i);
  };

  // Raised: stones, each a small component; loose gravel where enough of them gather.
  std::vector<std::vector<cv::Point>> groups;
  components(raised, 0.0, &groups);
  std::vector<Eigen::Vector3d> stones;  // x, y, height
  for (const auto& g : groups) {
    if (g.size() < 2) continue;
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    double h = 0;
    for (const auto& p : g) m += cellCentre(p.x, p.y), h = std::max(h, double(dz.at<float>(p.y, p.x)));
    m /= double(g.size());
    stones.emplace_back(m.x(), m.y(), h);
  }
  struct Footprint {
    Eigen::Vector2d centre;
    double radius;
  };
  std::vector<Footprint> gravel;
  {
    DisjointSets sets(int(stones.size()));
    // A sweep over x links the neighbours.
    std::vector<int> order(stones.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = int(i);
    std::sort(order.begin(), order.end(), [&](int l, int r) { return stones[l].x() < stones[r].x(); });
    for (std::size_t k = 0; k < order.size(); ++k)
      for (std::size_t m = k + 1; m < order.size() && stones[order[m]].x() - stones[order[k]].x() <= o.stone_link_m; ++m)
        if ((stones[order[m]].head<2>() - stones[order[k]].head<2>()).norm() <= o.stone_link_m)
          sets.unite(order[k], order[m]);
    std::vector<std::vector<int>> patches(stones.size());
    for (std::size_t i = 0; i < stones.size(); ++i) patches[sets.find(int(i))].push_back(int(i));
    for (const auto& members : patches) {
      if (int(members.size()) < o.gravel_min_stones) continue;
      std::vector<Eigen::Vector2d> xy;
      double h = 0;
      for (int i : members) xy.push_back(stones[i].head<2>()), h = std::max(h, stones[i].z());
      const CellShape s = shapeOf(xy, cell);
      double radius = 0;
      for (const auto& q : xy) radius = std::max(radius, (q - s.centroid).norm());
      gravel.push_back({s.centroid, radius + o.stone_link_m});
      Detection d;
      d.type = "loose_gravel";
      const int ci = int((s.centroid.x() - lo.x()) / cell), cj = int((s.centroid.y() - lo.y()) / cell);
      d.position = Eigen::Vector3d(s.centroid.x(), s.centroid.y(), surfaceZ(s.centroid, ci, cj));
      d.height_m = h;
      d.extent = Eigen::Vector3d(s.length, s.width, h);
      d.points = int(members.size());
      detections.push_back(d);
    }
  }
  auto inGravel = [&](const Eigen::Vector2d& q) {
    for (const auto& f : gravel)
      if ((q - f.centre).norm() <= f.radius) return true;
    return false;
  };

  // Sunk: potholes are compact and filled; the other pieces (outside gravel, whose gaps between
  // stones sink) are cracks, joined over `crack_link_m` into one line or network.
  auto describe = [&](const std::vector<cv::Point>& g, Detection* d) {
    std::vector<Eigen::Vector2d> xy;
    double depth = 0;
    for (const auto& p : g) {
      xy.push_back(cellCentre(p.x, p.y));
      depth = std::max(depth, -double(dz.at<float>(p.y, p.x)));
    }
    const CellShape s = shapeOf(xy, cell);
    const int ci = int((s.centroid.x() - lo.x()) / cell), cj = int((s.centroid.y() - lo.y()) / cell);
    d->position = Eigen::Vector3d(s.centroid.x(), s.centroid.y(), surfaceZ(s.centroid, ci, cj) - depth);
    d->height_m = -depth;
    d->area_m2 = double(g.size()) * cell * cell;
    d->extent = Eigen::Vector3d(s.length, s.width, depth);
    d->points = int(g.size());
    return s;
  };
  components(sunk, o.link_m, &groups);
  cv::Mat pieces(ny, nx, CV_8U, cv::Scalar(0));
  for (const auto& g : groups) {
    if (int(g.size()) < o.min_piece_cells) continue;
    Detection d;
    const CellShape s = describe(g, &d);
    const double fill = d.area_m2 / (s.length * s.width);
    if (int(g.size()) >= o.min_cells && d.area_m2 >= o.pothole_min_area_m2 && fill >= o.pothole_min_fill &&
        s.length / s.width <= o.pothole_max_elongation) {
      d.type = "pothole";
      detections.push_back(d);
    } else if (!inGravel(s.centroid)) {
      for (const auto& p : g) pieces.at<std::uint8_t>(p.y, p.x) = 1;
    }
  }
  components(pieces, o.crack_link_m, &groups);
  for (const auto& g : groups) {
    Detection d;
    const CellShape s = describe(g, &d);
    if (s.length < o.crack_min_length_m || int(g.size()) < o.min_cells) continue;
    d.type = "crack";
    const double fill = d.area_m2 / (s.length * s.width);
    const double along = std::abs(s.axis.x());  // the map's x runs along the road
    d.kind = s.width > o.alligator_min_width_m && fill < 0.2 ? "alligator"
             : along > std::cos(M_PI / 6)                      ? "longitudinal"
             : along < std::sin(M_PI / 6)                      ? "transverse"
                                                               : "diagonal";
    detections.push_back(d);
  }
  std::sort(detections.begin(), detections.end(), [](const Detection& l, const Detection& r) {
    return l.position.x() != r.position.x() ? l.position.x() < r.position.x() : l.position.y() < r.position.y();
  });
  if (stats) *stats = st;
  return detections;
}

}  // namespace scanbench
