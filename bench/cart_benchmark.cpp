// The vehicles in MuJoCo: simulated seconds per wall second and physics steps per second on
// one core. The rail cart on straight track and on a curve with cant and grade (the 100 m run
// is 1000 s of motion at 0.1 m/s: issue 5 asks for it in under 10 s); the road trailer on an
// ISO 8608 class B road at 0.4 m/s, by height-field cell size (mm).
//   build/bench/cart_benchmark
#include <benchmark/benchmark.h>

#include "scenes/RailWorld.hpp"
#include "scenes/RoadWorld.hpp"
#include "sim/RailCart.hpp"
#include "sim/RoadTrailer.hpp"

namespace scanbench {
namespace {

RailGeometry track(bool curved) {
  RailWorldOptions o;
  o.seed = 3;
  o.length_m = 110.0;
  o.ballast_stones_per_m2 = 0;  // only the geometry matters to the cart
  if (curved) {
    o.alignment.curves = {{10.0, 10.0, 60.0, 100.0, 60.0}};
    o.alignment.grade_percent = 1.0;
  }
  return buildRailWorldTile(o, 0.0, 1.0).rail;  // the geometry of the whole track
}

void simulate(benchmark::State& state, bool curved) {
  const RailGeometry g = track(curved);
  RailCartOptions o;
  o.speed_mps = 0.5;
  double simulated = 0;
  for (auto _ : state) {
    RailCart cart(g, o);
    cart.advanceTo(20.0);  // 20 s of motion
    simulated += cart.time();
    benchmark::DoNotOptimize(cart.T_world_cart());
  }
  state.counters["sim_s_per_s"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
  state.counters["steps_per_s"] = benchmark::Counter(simulated / o.timestep_s, benchmark::Counter::kIsRate);
}

void BM_CartStraight(benchmark::State& state) { simulate(state, false); }
void BM_CartCurve(benchmark::State& state) { simulate(state, true); }
void BM_Trailer(benchmark::State& state) {
  // The road as a world is sampled: a grid looked up bilinearly.
  const SampledRoadSurface height(iso8608Surface("B", 0.01, 10.0, 45.0, 7), -2.0, 23.98, -1.5, 1.5, 0.02);
  RoadTrailerOptions o;
  o.hfield_cell_m = state.range(0) * 1e-3;
  double simulated = 0;
  for (auto _ : state) {
    RoadTrailer trailer(o, std::cref(height));
    trailer.advanceTo(20.0);
    simulated += trailer.time();
    benchmark::DoNotOptimize(trailer.T_world_cart());
  }
  state.counters["sim_s_per_s"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
  state.counters["steps_per_s"] = benchmark::Counter(simulated / o.timestep_s, benchmark::Counter::kIsRate);
}

BENCHMARK(BM_CartStraight)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CartCurve)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Trailer)->Arg(20)->Arg(40)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
