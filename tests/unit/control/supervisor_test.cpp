// Unit tests of the safety supervisor (docs/contracts.md, "Safety states"): idle → homing → running →
// stopping → parked, a latched e-stop that wins over everything, and faults that stop the sculpture.
#include <gtest/gtest.h>

#include <vector>

#include "papilio/control/supervisor.hpp"

namespace papilio::control {
namespace {

SupervisorInputs done() {
  SupervisorInputs in;
  in.motion_done = true;
  return in;
}
SupervisorInputs request() {
  SupervisorInputs in;
  in.stop_requested = true;
  return in;
}
SupervisorInputs estop_press() {
  SupervisorInputs in;
  in.estop_edge = true;
  in.estop_asserted = true;
  return in;
}

// A supervisor brought to `target` through the normal path.
SafetySupervisor in_state(SafetyState target) {
  SafetySupervisor s;
  if (target == SafetyState::idle) return s;
  if (target == SafetyState::estop) {
    s.update(estop_press());
    return s;
  }
  s.start();
  if (target == SafetyState::homing) return s;
  s.update(done());
  if (target == SafetyState::running) return s;
  s.update(request());
  if (target == SafetyState::stopping) return s;
  s.update(done());
  return s;  // parked
}

TEST(SafetySupervisor, WalksTheNormalPathAndAllowsPowerOnlyWhileMoving) {
  SafetySupervisor s;
  EXPECT_EQ(s.state(), SafetyState::idle);
  EXPECT_FALSE(s.power_allowed());
  EXPECT_EQ(s.reason(), StopReason::none);

  // Nothing happens in idle until start().
  EXPECT_EQ(s.update(done()), SafetyState::idle);
  EXPECT_FALSE(s.changed());

  s.start();
  EXPECT_EQ(s.state(), SafetyState::homing);
  EXPECT_TRUE(s.power_allowed());
  // Homing holds until the ramp has arrived.
  EXPECT_EQ(s.update({}), SafetyState::homing);
  EXPECT_FALSE(s.changed());
  EXPECT_EQ(s.update(done()), SafetyState::running);
  EXPECT_TRUE(s.changed());
  EXPECT_TRUE(s.power_allowed());
  // Running is not ended by motion_done, only by a stop.
  EXPECT_EQ(s.update(done()), SafetyState::running);
  EXPECT_FALSE(s.changed());
  EXPECT_EQ(s.update(request()), SafetyState::stopping);
  EXPECT_TRUE(s.changed());
  EXPECT_TRUE(s.power_allowed());
  EXPECT_EQ(s.reason(), StopReason::requested);
  // The request stays asserted while the stop ramp runs; it does not restart anything.
  EXPECT_EQ(s.update(request()), SafetyState::stopping);
  SupervisorInputs arrived = request();
  arrived.motion_done = true;
  EXPECT_EQ(s.update(arrived), SafetyState::parked);
  EXPECT_TRUE(s.changed());
  EXPECT_FALSE(s.power_allowed());
  EXPECT_EQ(s.reason(), StopReason::requested);
  // start() only works from idle.
  s.start();
  EXPECT_EQ(s.state(), SafetyState::parked);
  EXPECT_EQ(s.estops(), 0);
}

TEST(SafetySupervisor, StartIsANoOpOutsideIdle) {
  for (SafetyState st :
       {SafetyState::homing, SafetyState::running, SafetyState::stopping, SafetyState::parked, SafetyState::estop}) {
    SafetySupervisor s = in_state(st);
    ASSERT_EQ(s.state(), st);
    s.start();
    EXPECT_EQ(s.state(), st) << to_string(st);
  }
}

TEST(SafetySupervisor, EstopFromEveryStateLatchesAndCutsPower) {
  for (SafetyState st :
       {SafetyState::idle, SafetyState::homing, SafetyState::running, SafetyState::stopping, SafetyState::parked}) {
    SCOPED_TRACE(std::string(to_string(st)));
    SafetySupervisor s = in_state(st);
    ASSERT_EQ(s.state(), st);
    EXPECT_EQ(s.update(estop_press()), SafetyState::estop);
    EXPECT_TRUE(s.changed());
    EXPECT_FALSE(s.power_allowed());
    EXPECT_EQ(s.estops(), 1);
    // Latched: released, nothing else asked, it stays.
    EXPECT_EQ(s.update({}), SafetyState::estop);
    EXPECT_FALSE(s.changed());
    EXPECT_EQ(s.update(done()), SafetyState::estop);
    EXPECT_EQ(s.update(request()), SafetyState::estop);
    s.start();
    EXPECT_EQ(s.state(), SafetyState::estop);
    EXPECT_FALSE(s.power_allowed());
  }
}

TEST(SafetySupervisor, AHeldLineWithoutAnEdgeAlsoLatches) {
  // An e-stop input that is asserted (or unreadable, which the loop reports as asserted) counts
  // even when the press itself was missed.
  SafetySupervisor s = in_state(SafetyState::running);
  SupervisorInputs held;
  held.estop_asserted = true;
  EXPECT_EQ(s.update(held), SafetyState::estop);
  EXPECT_EQ(s.estops(), 1);
  // Holding it does not count again.
  EXPECT_EQ(s.update(held), SafetyState::estop);
  EXPECT_EQ(s.estops(), 1);
}

TEST(SafetySupervisor, EstopWinsOverFaultsAndResetsInTheSameTick) {
  SafetySupervisor s = in_state(SafetyState::running);
  SupervisorInputs in = estop_press();
  in.bus_lost = true;
  in.reset = true;
  in.stop_requested = true;
  in.motion_done = true;
  EXPECT_EQ(s.update(in), SafetyState::estop);
  EXPECT_EQ(s.reason(), StopReason::none);  // an e-stop is not a controlled stop
  EXPECT_FALSE(s.power_allowed());
}

TEST(SafetySupervisor, ResetIsRefusedWhileHeldAndAcceptedAfterRelease) {
  SafetySupervisor s = in_state(SafetyState::running);
  s.update(estop_press());
  ASSERT_EQ(s.state(), SafetyState::estop);

  SupervisorInputs reset_held;
  reset_held.reset = true;
  reset_held.estop_asserted = true;
  EXPECT_EQ(s.update(reset_held), SafetyState::estop);
  EXPECT_EQ(s.refused_resets(), 1);
  EXPECT_EQ(s.update(reset_held), SafetyState::estop);
  EXPECT_EQ(s.refused_resets(), 2);
  EXPECT_FALSE(s.power_allowed());

  // Released but no reset: still latched.
  EXPECT_EQ(s.update({}), SafetyState::estop);

  SupervisorInputs reset;
  reset.reset = true;
  EXPECT_EQ(s.update(reset), SafetyState::idle);
  EXPECT_TRUE(s.changed());
  EXPECT_EQ(s.refused_resets(), 2);
  EXPECT_FALSE(s.power_allowed());
  // From idle it can home again.
  s.start();
  EXPECT_EQ(s.state(), SafetyState::homing);
  EXPECT_TRUE(s.power_allowed());
  EXPECT_EQ(s.update(done()), SafetyState::running);
  // A second press counts again.
  s.update(estop_press());
  EXPECT_EQ(s.estops(), 2);
}

TEST(SafetySupervisor, ANewPressInTheResetTickKeepsItLatched) {
  SafetySupervisor s = in_state(SafetyState::estop);
  SupervisorInputs in;
  in.reset = true;
  in.estop_edge = true;  // pressed and released again between two ticks
  EXPECT_EQ(s.update(in), SafetyState::estop);
}

TEST(SafetySupervisor, ResetOutsideEstopChangesNothing) {
  for (SafetyState st : {SafetyState::idle, SafetyState::homing, SafetyState::running, SafetyState::parked}) {
    SafetySupervisor s = in_state(st);
    SupervisorInputs reset;
    reset.reset = true;
    EXPECT_EQ(s.update(reset), st) << to_string(st);
  }
}

struct FaultCase {
  const char* name;
  SupervisorInputs in;
  StopReason reason;
};

std::vector<FaultCase> fault_cases() {
  FaultCase bus{"bus_lost", {}, StopReason::bus_lost};
  bus.in.bus_lost = true;
  FaultCase stall{"loop_stalled", {}, StopReason::loop_stalled};
  stall.in.loop_stalled = true;
  FaultCase over{"overruns", {}, StopReason::overruns};
  over.in.overruns = true;
  FaultCase track{"tracking_lost", {}, StopReason::tracking_lost};
  track.in.tracking_lost = true;
  return {bus, stall, over, track};
}

TEST(SafetySupervisor, FaultsGiveAControlledStopWithTheirReason) {
  for (const FaultCase& f : fault_cases()) {
    for (SafetyState st : {SafetyState::homing, SafetyState::running}) {
      SCOPED_TRACE(std::string(f.name) + " in " + std::string(to_string(st)));
      SafetySupervisor s = in_state(st);
      EXPECT_EQ(s.update(f.in), SafetyState::stopping);
      EXPECT_EQ(s.reason(), f.reason);
      EXPECT_TRUE(s.power_allowed());  // the stop ramp needs power
      // The fault persists; the ramp still ends in parked.
      SupervisorInputs arrived = f.in;
      arrived.motion_done = true;
      EXPECT_EQ(s.update(arrived), SafetyState::parked);
      EXPECT_EQ(s.reason(), f.reason);
      EXPECT_FALSE(s.power_allowed());
    }
    // In idle nothing is moving: straight to parked.
    SafetySupervisor idle;
    EXPECT_EQ(idle.update(f.in), SafetyState::parked) << f.name;
    EXPECT_EQ(idle.reason(), f.reason) << f.name;
  }
}

TEST(SafetySupervisor, FaultsAreRankedBusThenStallThenOverrunsThenTracking) {
  SupervisorInputs all;
  all.bus_lost = all.loop_stalled = all.overruns = all.stop_requested = true;
  SafetySupervisor a = in_state(SafetyState::running);
  a.update(all);
  EXPECT_EQ(a.reason(), StopReason::bus_lost);
  SupervisorInputs two;
  two.loop_stalled = two.overruns = two.stop_requested = true;
  SafetySupervisor b = in_state(SafetyState::running);
  b.update(two);
  EXPECT_EQ(b.reason(), StopReason::loop_stalled);
  SupervisorInputs one;
  one.overruns = one.tracking_lost = one.stop_requested = true;
  SafetySupervisor c = in_state(SafetyState::running);
  c.update(one);
  EXPECT_EQ(c.reason(), StopReason::overruns);
  SupervisorInputs last;
  last.tracking_lost = last.stop_requested = true;
  SafetySupervisor d = in_state(SafetyState::running);
  d.update(last);
  EXPECT_EQ(d.reason(), StopReason::tracking_lost);
}

TEST(SafetySupervisor, AFaultOutranksAnEarlierRequest) {
  for (const FaultCase& f : fault_cases()) {
    SCOPED_TRACE(f.name);
    SafetySupervisor s = in_state(SafetyState::running);
    s.update(request());
    ASSERT_EQ(s.state(), SafetyState::stopping);
    ASSERT_EQ(s.reason(), StopReason::requested);
    SupervisorInputs in = f.in;
    in.stop_requested = true;
    EXPECT_EQ(s.update(in), SafetyState::stopping);  // still the same ramp, not restarted
    EXPECT_FALSE(s.changed());
    EXPECT_EQ(s.reason(), f.reason);
  }
}

TEST(SafetySupervisor, TheFirstFaultIsKeptAndARequestDoesNotOverwriteIt) {
  SafetySupervisor s = in_state(SafetyState::running);
  SupervisorInputs over;
  over.overruns = true;
  s.update(over);
  ASSERT_EQ(s.reason(), StopReason::overruns);
  SupervisorInputs bus;
  bus.bus_lost = true;
  bus.stop_requested = true;
  s.update(bus);
  EXPECT_EQ(s.reason(), StopReason::overruns);
  s.update(request());
  EXPECT_EQ(s.reason(), StopReason::overruns);
  EXPECT_EQ(s.state(), SafetyState::stopping);
}

TEST(SafetySupervisor, AFaultWhileParkedDoesNotRestartMotion) {
  SafetySupervisor s = in_state(SafetyState::parked);
  SupervisorInputs bus;
  bus.bus_lost = true;
  EXPECT_EQ(s.update(bus), SafetyState::parked);
  EXPECT_FALSE(s.power_allowed());
}

TEST(SafetySupervisor, StopNamesAreDistinct) {
  EXPECT_EQ(to_string(SafetyState::estop), "e-stop");
  EXPECT_EQ(to_string(StopReason::bus_lost), "bus lost");
  EXPECT_NE(to_string(StopReason::loop_stalled), to_string(StopReason::overruns));
}

}  // namespace
}  // namespace papilio::control
