// One whole control tick: model substeps, joint map, limiter, guard, calibration and the sim bus
// write and read, for the default sculpture of config/sim.toml in lockstep; and the whole tick of
// config/flock-24.toml (24 butterflies, 96 joints, six buses) on 1 and 2 flock threads, with its
// p50 and p99 (the figures: docs/flock.md, "What it costs").
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/flight/flock.hpp"
#include "papilio/flight/worker_pool.hpp"

namespace {

void BM_ControlTick(benchmark::State& state) {
  auto settings = papilio::app::load_settings(PAPILIO_SOURCE_DIR "/config/sim.toml");
  settings.flight.wing_triangles = static_cast<int>(state.range(0));
  papilio::flight::FlightModel model(settings.flight);
  papilio::app::Hardware world(settings, true);
  papilio::control::ControlLoop loop(world.sculpture(model), settings.safety, settings.limiter);
  std::string error;
  if (!loop.start(error)) state.SkipWithError(error.c_str());
  const std::int64_t period = 10000000;
  auto tick = [&] {
    loop.run(1);
    world.advance_to(loop.loop_elapsed_ns() + period);
  };
  for (int i = 0; i < 600; ++i) tick();  // past homing and start-up
  for (auto _ : state) tick();
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ControlTick)->Arg(2096)->Arg(64)->Unit(benchmark::kMicrosecond);

void BM_Flock24Tick(benchmark::State& state) {
  const auto settings = papilio::app::load_settings(PAPILIO_SOURCE_DIR "/config/flock-24.toml");
  papilio::flight::Flock flock(settings.flock_params());
  const int threads = static_cast<int>(state.range(0));
  std::unique_ptr<papilio::flight::WorkerPool> pool;
  if (threads > 1) pool = std::make_unique<papilio::flight::WorkerPool>(threads);
  papilio::app::Hardware world(settings, true);
  papilio::control::Sculpture sculpture = world.sculpture(flock.butterfly(0));
  sculpture.flight = nullptr;
  sculpture.flock = &flock;
  sculpture.pool = pool.get();
  papilio::control::ControlLoop loop(std::move(sculpture), settings.safety, settings.limiter);
  std::string error;
  if (!loop.start(error)) state.SkipWithError(error.c_str());
  const auto period = static_cast<std::int64_t>(settings.period_s() * 1e9);
  auto tick = [&] {
    loop.run(1);
    world.advance_to(loop.loop_elapsed_ns() + period);
  };
  for (int i = 0; i < 600; ++i) tick();  // past homing and start-up
  std::vector<double> us;
  us.reserve(100000);
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    tick();
    us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(us.begin(), us.end());
  if (!us.empty()) {
    state.counters["p50_us"] = us[us.size() / 2];
    state.counters["p99_us"] = us[std::min(us.size() - 1, us.size() * 99 / 100)];
    state.counters["period_us"] = settings.period_s() * 1e6;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Flock24Tick)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond)->UseRealTime();

}  // namespace
