// Inspection on fixed-seed data: change detection (the thesis's octree detector with PCL, and
// ours with its level of detection) on the same pair of maps, and the IRI of a 100 m profile.
// Maps: 1.0 x 0.6 m of ground at 5 mm (24k points, 1 mm noise per run) with 5 raised discs
// (10 mm high, 2 cm across) and 2 pits (8 mm deep) in the new run. Counters: detections, and
// of the 7 changes how many a detection lies within 2 cm of.
//   build/bench/inspection_benchmark [--benchmark_repetitions=5]
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "core/ChangeDetector.hpp"
#include "core/LodChangeDetector.hpp"
#include "core/PointMap.hpp"
#include "core/Roughness.hpp"

namespace scanbench {
namespace {

struct Maps {
  std::vector<MapPoint> prior, next;
  std::vector<Eigen::Vector3d> changes;
};

const Maps& maps() {
  static const Maps m = [] {
    Maps m;
    const std::vector<Eigen::Vector2d> bumps = {{0.15, 0.1}, {0.35, 0.45}, {0.5, 0.3}, {0.7, 0.15}, {0.85, 0.5}};
    const std::vector<Eigen::Vector2d> pits = {{0.25, 0.3}, {0.6, 0.5}};
    for (const auto& b : bumps) m.changes.push_back({b.x(), b.y(), 0.01});
    for (const auto& p : pits) m.changes.push_back({p.x(), p.y(), -0.008});
    std::mt19937_64 rng(5);
    std::normal_distribution<double> noise(0.0, 0.001);
    const auto ground = [](double x, double y) { return 0.003 * std::sin(7 * x) * std::cos(5 * y); };
    for (int run = 0; run < 2; ++run)
      for (double x = 0; x < 1.0; x += 0.005)
        for (double y = 0; y < 0.6; y += 0.005) {
          double z = ground(x, y);
          if (run == 1) {
            for (const auto& b : bumps)
              if ((Eigen::Vector2d(x, y) - b).norm() < 0.01) z += 0.01;
            for (const auto& p : pits)
              if ((Eigen::Vector2d(x, y) - p).norm() < 0.01) z -= 0.008;
          }
          MapPoint pt;
          pt.position = Eigen::Vector3f(float(x), float(y), float(z + noise(rng)));
          pt.normal = Eigen::Vector3f::UnitZ();
          pt.rgb = {120, 110, 100};
          pt.observations = 12;
          pt.spread_m = 0.001f;
          (run == 0 ? m.prior : m.next).push_back(pt);
        }
    return m;
  }();
  return m;
}

int found(const std::vector<Detection>& d) {
  int n = 0;
  for (const auto& c : maps().changes)
    for (const auto& e : d)
      if ((e.position.head<2>() - c.head<2>()).norm() < 0.02) {
        ++n;
        break;
      }
  return n;
}

void BM_ChangeDetection_Thesis(benchmark::State& state) {
  const PointMap prior(maps().prior);
  std::vector<Detection> d;
  for (auto _ : state) d = detectChanges(maps().next, prior, ChangeDetectorOptions{});
  state.counters["detections"] = double(d.size());
  state.counters["changes_found_of_7"] = found(d);
}
BENCHMARK(BM_ChangeDetection_Thesis)->Unit(benchmark::kMillisecond);

void BM_ChangeDetection_Ours(benchmark::State& state) {
  const PointMap prior(maps().prior);
  std::vector<Detection> d;
  for (auto _ : state) d = detectChangesLod(maps().next, prior, LodChangeOptions{});
  state.counters["detections"] = double(d.size());
  state.counters["changes_found_of_7"] = found(d);
}
BENCHMARK(BM_ChangeDetection_Ours)->Unit(benchmark::kMillisecond);

/// 100 m of a class-C-like profile at 1 cm: white noise shaped by 1/n^2 (an integrated random
/// walk), fixed seed.
void BM_Iri_100m(benchmark::State& state) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> step(0.0, 0.0004);
  std::vector<double> z(10001, 0.0);
  double slope = 0;
  for (std::size_t i = 1; i < z.size(); ++i) {
    slope = 0.995 * slope + step(rng) * 0.05;
    z[i] = z[i - 1] + slope * 0.01 + step(rng) * 0.1;
  }
  double iri = 0;
  for (auto _ : state) benchmark::DoNotOptimize(iri = internationalRoughnessIndex(z, 0.01));
  state.counters["iri_m_per_km"] = iri;
  state.counters["samples"] = double(z.size());
}
BENCHMARK(BM_Iri_100m)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
