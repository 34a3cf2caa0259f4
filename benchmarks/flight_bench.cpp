// Benchmarks of the flight model: the aerodynamic kernel on the paper's 2,096-triangle monarch,
// one whole model step, and how many simulated seconds run per wall-clock second.
#include <benchmark/benchmark.h>

#include "papilio/flight/aero.hpp"
#include "papilio/flight/model.hpp"
#include "papilio/flight/wing.hpp"

namespace {

using namespace papilio::flight;

// The aerodynamic force on all four wings of the default monarch (2,096 triangles) for one step:
// fore and hind, left (+1) and right (-1), at mid-downstroke of an 11 Hz, 150° stroke in 1 m/s of
// forward flight.
void BM_AeroForceMonarch2096(benchmark::State& state) {
  const FlightParams params;
  const Wings wings = build_wings(params.species, params.wing_triangles, params.wing_area());
  const float flap_rate = static_cast<float>(kTwoPi * 11.0 * deg2rad(75.0));  // ≈ 90 rad/s
  const WingMotion left{{-1.0f, 0.05f, 0.3f}, {flap_rate, 2.0f, 5.0f}, 1.0f};
  const WingMotion right{{-1.0f, -0.05f, 0.3f}, {-flap_rate, 2.0f, -5.0f}, -1.0f};
  const double rho = params.air_density_kgpm3;
  for (auto _ : state) {
    Vec3 f = wing_force(wings.fore, left, params.lift_model, rho);
    f += wing_force(wings.fore, right, params.lift_model, rho);
    f += wing_force(wings.hind, left, params.lift_model, rho);
    f += wing_force(wings.hind, right, params.lift_model, rho);
    benchmark::DoNotOptimize(f);
  }
  state.SetItemsProcessed(state.iterations() * wings.triangle_count());
  state.counters["triangles"] = wings.triangle_count();
}
BENCHMARK(BM_AeroForceMonarch2096);

// One whole FlightModel::step() with the defaults (maneuver, four wings' aero, vortex, attraction,
// integration).
void BM_FlightStep(benchmark::State& state) {
  FlightModel model{FlightParams{}};
  for (auto _ : state) {
    model.step();
    benchmark::DoNotOptimize(model.state().position_m);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FlightStep);

// One simulated second (1,000 steps of 1 ms) per iteration, with the full-resolution wing and a
// coarse 64-triangle one; sim_s_per_wall_s is how much faster than real time the model runs.
void BM_Lockstep(benchmark::State& state) {
  FlightParams params;
  params.wing_triangles = static_cast<int>(state.range(0));
  FlightModel model(params);
  const int steps = static_cast<int>(std::lround(1.0 / params.dt_s));
  for (auto _ : state) {
    for (int k = 0; k < steps; ++k) model.step();
    benchmark::DoNotOptimize(model.state().position_m);
  }
  state.counters["sim_s_per_wall_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * steps * params.dt_s, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Lockstep)->Arg(2096)->Arg(64)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
