// The rail cart in MuJoCo: simulated seconds per wall second and physics steps per second on
// one core, on straight track and on a curve with cant and grade (the 100 m run is 1000 s of
// motion at 0.1 m/s: issue 5 asks for it in under 10 s).
//   build/bench/cart_benchmark
#include <benchmark/benchmark.h>

#include "scenes/RailWorld.hpp"
#include "sim/RailCart.hpp"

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
BENCHMARK(BM_CartStraight)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CartCurve)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
