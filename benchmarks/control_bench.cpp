// One whole control tick: model substeps, joint map, limiter, guard, calibration and the sim bus
// write and read, for the default sculpture of config/sim.toml in lockstep.
#include <benchmark/benchmark.h>

#include <memory>

#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/control/loop.hpp"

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

}  // namespace
