// The control loop flying a flock (docs/flock.md): config/flock-24.toml in lockstep, as `papilio run
// --fast` flies it. Each butterfly's joints follow their own butterfly; an e-stop cuts every bus
// and the relay at the next tick; a lost bus stops them all unless it is not critical, when the
// others fly on and it rejoins; the same seed gives the same commands on 1, 2 and 4 threads.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <set>
#include <vector>

#include "../../support/slow_builds.hpp"
#include "papilio/app/config/settings.hpp"
#include "papilio/app/hardware/hardware.hpp"
#include "papilio/control/loop.hpp"
#include "papilio/flight/flock.hpp"
#include "papilio/flight/worker_pool.hpp"
#include "papilio/sim/sim_gpio.hpp"
#include "papilio/sim/sim_servo_bus.hpp"

namespace papilio::control {
namespace {

// The example installation, homing in a fifth of a second: these tests are about the flight and
// the buses, and under qemu-user every tick of 24 butterflies counts.
app::Settings flock24() {
  app::Settings s = app::load_settings(fmt::format("{}/config/flock-24.toml", PAPILIO_SOURCE_DIR));
  s.safety.homing_min_s = 0.2;
  return s;
}

// flock-24 in lockstep, the simulated hardware moved on after every tick as run's driver does.
struct FlockRig {
  app::Settings s;
  std::unique_ptr<app::Hardware> world;
  std::unique_ptr<flight::Flock> flock;
  std::unique_ptr<flight::WorkerPool> pool;
  std::unique_ptr<ControlLoop> loop;
  std::int64_t period_ns = 0;

  class Driver final : public TickObserver {
   public:
    explicit Driver(FlockRig& rig) : rig_(rig) {}
    void on_tick(const TickSample&) override { rig_.world->advance_to(rig_.loop->loop_elapsed_ns() + rig_.period_ns); }

   private:
    FlockRig& rig_;
  } driver{*this};

  explicit FlockRig(app::Settings settings, int threads = 1) : s(std::move(settings)) {
    period_ns = std::llround(s.period_s() * 1e9);
    world = std::make_unique<app::Hardware>(s, true);
    flock = std::make_unique<flight::Flock>(s.flock_params());
    if (threads > 1) pool = std::make_unique<flight::WorkerPool>(threads);
    Sculpture sculpture = world->sculpture(flock->butterfly(0));
    sculpture.flight = nullptr;
    sculpture.flock = flock.get();
    sculpture.pool = pool.get();
    loop = std::make_unique<ControlLoop>(std::move(sculpture), s.safety, s.limiter);
    std::string error;
    EXPECT_TRUE(loop->start(error)) << error;
  }
  bool run(std::int64_t n) { return loop->run(n, &driver); }
  bool run_until_running(std::int64_t max_ticks = 3000) {
    for (std::int64_t k = 0; k < max_ticks && loop->sample().state != SafetyState::running; ++k)
      if (!run(1)) return false;
    return loop->sample().state == SafetyState::running;
  }
  sim::SimServoBus& bus(std::size_t b) { return *world->sim_bus(b); }
};

TEST(FlockLoop, EachButterflysJointsFollowTheirOwnButterfly) {
  FlockRig rig(flock24());
  ASSERT_EQ(rig.loop->butterflies(), 24);
  ASSERT_TRUE(rig.run_until_running());
  ASSERT_TRUE(rig.run(static_cast<std::int64_t>(testing::slow_build_share(600L, 4))));
  const TickSample& x = rig.loop->sample();
  ASSERT_EQ(x.butterflies, 24);
  ASSERT_NE(x.flock, nullptr);
  EXPECT_EQ(x.flying, 24) << "every butterfly flaps in steady flight";
  // Twenty-four flights: as many places, and as many flap phases (each its own performer).
  std::set<long> phases;
  std::set<std::array<long, 3>> places;
  for (int b = 0; b < 24; ++b) {
    phases.insert(std::lround(x.flock[b].flap_phase_deg * 100.0));
    const flight::Vec3& p = x.flock[b].position;
    places.insert({std::lround(p.x() * 1000.0), std::lround(p.y() * 1000.0), std::lround(p.z() * 1000.0)});
  }
  EXPECT_GE(phases.size(), 20u);
  EXPECT_EQ(places.size(), 24u);
  // Butterfly 0's view is the sample's own fields.
  EXPECT_EQ(x.position, x.flock[0].position);
  // A butterfly's two flaps mirror each other (left +, right -) about their own mean, and differ
  // from another butterfly's: the commands are its own.
  const auto& j = rig.s.joints;
  ASSERT_EQ(j[0].name, "b01.left_flap");
  ASSERT_EQ(j[1].name, "b01.right_flap");
  EXPECT_NEAR(x.cmd_deg[0] - control::home_degrees(j[0], rig.s.flight.maneuver),
              -(x.cmd_deg[1] - control::home_degrees(j[1], rig.s.flight.maneuver)), 1e-6);
  int differ = 0;
  for (std::size_t k = 4; k < j.size(); k += 4) differ += std::abs(x.cmd_deg[k] - x.cmd_deg[0]) > 0.5 ? 1 : 0;
  EXPECT_GE(differ, 20);
}

TEST(FlockLoop, AnEstopCutsEveryBusAndTheRelayAtTheNextTick) {
  FlockRig rig(flock24());
  ASSERT_TRUE(rig.run_until_running());
  ASSERT_TRUE(rig.run(50));
  for (std::size_t b = 0; b < 6; ++b) ASSERT_TRUE(rig.bus(b).powered());
  ASSERT_TRUE(rig.world->relay().asserted());
  rig.world->estop()->press();
  ASSERT_TRUE(rig.run(1));
  EXPECT_EQ(rig.loop->sample().state, SafetyState::estop);
  EXPECT_FALSE(rig.world->relay().asserted()) << "the relay opens on the tick after the press";
  for (std::size_t b = 0; b < 6; ++b) EXPECT_FALSE(rig.bus(b).powered()) << rig.s.buses[b].name;
  EXPECT_EQ(rig.loop->sample().flying, 0);
}

TEST(FlockLoop, ALostBusStopsThemAllByDefault) {
  FlockRig rig(flock24());
  ASSERT_TRUE(rig.run_until_running());
  ASSERT_TRUE(rig.run(100));
  rig.bus(2).set_dead(true);
  bool parked = false;
  for (int k = 0; k < 1000 && !parked; ++k) parked = !rig.run(1);
  ASSERT_TRUE(parked) << "a critical bus lost: a controlled stop of every butterfly";
  EXPECT_EQ(rig.loop->supervisor().reason(), StopReason::bus_lost);
  EXPECT_EQ(rig.loop->lost_bus(), 2);
}

TEST(FlockLoop, ABusThatIsNotCriticalFailsAloneAndRejoins) {
  app::Settings s = flock24();
  s.buses[2].critical = false;
  FlockRig rig(std::move(s));
  ASSERT_TRUE(rig.run_until_running());
  ASSERT_TRUE(rig.run(100));
  // board3 carries b09..b12: joints 32..47.
  const std::size_t first = 32, last = 47;
  ASSERT_EQ(rig.s.joints[first].bus, 2);
  ASSERT_EQ(rig.s.joints[last].bus, 2);
  rig.bus(2).set_dead(true);
  std::uint32_t out_seen = 0;
  double moved_elsewhere = 0.0;
  const double before = rig.loop->sample().cmd_deg[0];
  for (int k = 0; k < 100; ++k) {  // a second out, well past bus_timeout_s
    ASSERT_TRUE(rig.run(1));
    ASSERT_EQ(rig.loop->sample().state, SafetyState::running) << "the other buses fly on";
    out_seen |= rig.loop->sample().buses_out;
    moved_elsewhere = std::max(moved_elsewhere, std::abs(rig.loop->sample().cmd_deg[0] - before));
  }
  EXPECT_EQ(out_seen, 1U << 2) << "board3 is shown out, and only it";
  EXPECT_GT(moved_elsewhere, 5.0) << "board1's joints kept flapping";
  rig.bus(2).set_dead(false);
  bool rejoined = false, back = false;
  for (int k = 0; k < 500 && !back; ++k) {
    ASSERT_TRUE(rig.run(1));
    ASSERT_EQ(rig.loop->sample().state, SafetyState::running);
    rejoined = rejoined || (rig.loop->sample().rejoining_buses & (1U << 2)) != 0;
    back = rejoined && rig.loop->sample().rejoining_buses == 0;
  }
  EXPECT_TRUE(rejoined) << "its joints homed again from where their servos were";
  EXPECT_TRUE(back) << "and blended back into the flight";
  EXPECT_EQ(rig.loop->sample().buses_out, 0U);
}

TEST(FlockLoop, TheSameCommandsOnOneTwoAndFourThreads) {
  const std::int64_t ticks = testing::slow_build_share(400L, 4);
  std::vector<std::vector<double>> runs;
  for (const int threads : {1, 2, 4}) {
    FlockRig rig(flock24(), threads);
    ASSERT_TRUE(rig.run_until_running());
    std::vector<double> cmds;
    for (std::int64_t k = 0; k < ticks; ++k) {
      ASSERT_TRUE(rig.run(1));
      const TickSample& x = rig.loop->sample();
      for (int j = 0; j < x.joints; ++j) cmds.push_back(x.cmd_deg[static_cast<std::size_t>(j)]);
      for (int b = 0; b < x.butterflies; ++b) cmds.push_back(x.flock[b].position.x());
    }
    runs.push_back(std::move(cmds));
  }
  ASSERT_EQ(runs[0].size(), runs[1].size());
  EXPECT_TRUE(runs[0] == runs[1]) << "2 threads differ from 1";
  EXPECT_TRUE(runs[0] == runs[2]) << "4 threads differ from 1";
}

}  // namespace
}  // namespace papilio::control
