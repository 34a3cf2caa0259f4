// Benchmarks of the flock (docs/model.md §7): simulated seconds per wall-clock second of 200
// butterflies at 1 ms steps, with coarse 64-triangle wings and with the full 2,096-triangle
// monarch, on 1 and 2 worker threads (the caller's included). Issue 18's targets: 200 coarse at
// 5x real time or more on one thread, 200 full-mesh in real time on two.
#include <benchmark/benchmark.h>

#include <cmath>

#include "papilio/flight/flock.hpp"
#include "papilio/flight/worker_pool.hpp"

namespace {

using namespace papilio::flight;

const PathParams kBed{{{0, 0, 1.5}, {2, -0.5, 1.6}, {4, 0, 1.5}, {4, 3, 1.6}, {2, 3.5, 1.5}, {0, 3, 1.4}}, 0.5, true};

// The crowd: 200 butterflies on a 10 x 5 x 4 lattice 0.5 m apart, all flying lanes of one loop
// round a 4 m x 3 m bed, each from a keypoint of its own: every one has most of the flock within
// the neighbour grid's reach, the neighbour search's worst case.
FlockParams crowd(int triangles) {
  FlockParams f;
  for (int i = 0; i < 200; ++i) {
    FlightParams p;
    p.wing_triangles = triangles;
    p.seed = 1000 + static_cast<std::uint64_t>(i);
    const int row = (i / 10) % 5, layer = i / 50;
    p.start_position_m = Vec3(0.5 * (i % 10), 0.5 * row, 0.8 + 0.5 * layer);
    p.path = offset_path(kBed, Vec3(0.0, 0.0, 0.15 * (i % 8) - 0.5));
    p.path.first_keypoint = i % 6;
    f.butterflies.push_back(p);
  }
  return f;
}

// A room: eight groups of 25, each round a bed of its own in a 4 x 2 grid of beds 5 m apart
// (a 19 m x 8.5 m room), each group on a 5 x 5 lattice 0.4 m apart: an installation's density.
FlockParams room(int triangles) {
  FlockParams f;
  for (int i = 0; i < 200; ++i) {
    const int g = i / 25, k = i % 25, bed_row = g / 4, row = k / 5;
    const Vec3 bed(5.0 * (g % 4), 5.0 * bed_row, 0.0);
    FlightParams p;
    p.wing_triangles = triangles;
    p.seed = 1000 + static_cast<std::uint64_t>(i);
    p.start_position_m = bed + Vec3(0.4 * (k % 5), 0.4 * row, 1.5);
    p.path = offset_path(kBed, bed + Vec3(0.0, 0.0, 0.1 * (k % 5) - 0.2));
    p.path.first_keypoint = k % 6;
    f.butterflies.push_back(p);
  }
  return f;
}

// Args: wing triangles (all four wings), threads, layout (0: the room, 1: the crowd). One
// iteration is 0.1 simulated second (100 steps).
void BM_Flock200(benchmark::State& state) {
  const int triangles = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  Flock flock(state.range(2) == 0 ? room(triangles) : crowd(triangles));
  WorkerPool pool(threads);
  for (int k = 0; k < 50; ++k) flock.step(pool);  // past the first steps
  constexpr int kSteps = 100;
  const double dt = flock.butterfly(0).params().dt_s;
  for (auto _ : state) {
    for (int k = 0; k < kSteps; ++k) flock.step(pool);
    benchmark::DoNotOptimize(flock.butterfly(0).state().position_m);
  }
  state.counters["sim_s_per_wall_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kSteps * dt, benchmark::Counter::kIsRate);
  state.counters["contacts"] = static_cast<double>(flock.contacts());
}
BENCHMARK(BM_Flock200)
    ->ArgNames({"triangles", "threads", "crowd"})
    ->ArgsProduct({{64, 2096}, {1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// One fork and join of an empty job: what the pool adds to every step.
void BM_PoolRoundTrip(benchmark::State& state) {
  WorkerPool pool(static_cast<int>(state.range(0)));
  auto job = [](int, int) {};
  for (auto _ : state) pool.run(job);
}
BENCHMARK(BM_PoolRoundTrip)->Arg(1)->Arg(2)->UseRealTime();

}  // namespace
