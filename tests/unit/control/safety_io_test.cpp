// control::SafetyIo, the safety I/O the control loop and the bench share: servo power in the one
// safe order, an e-stop that cannot be read counts as pressed, the reset button read in the tick,
// the status LED, and the loop-rate rule at open.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "papilio/control/loop.hpp"
#include "papilio/control/safety_io.hpp"
#include "papilio/sim/sim_gpio.hpp"
#include "papilio/sim/sim_servo_bus.hpp"
#include "papilio/sim/virtual_clock.hpp"

namespace {

using namespace papilio;

// Records the order in which the relay and the buses' outputs change.
std::vector<std::string> g_events;

class RecordingRelay final : public hal::DigitalOut {
 public:
  hal::Status write(bool on) override {
    if (on != level_) g_events.push_back(on ? "relay closed" : "relay open");
    level_ = on;
    return hal::Status::ok;
  }
  bool asserted() const override { return level_; }

 private:
  bool level_ = true;  // a previous program left it closed
};

class RecordingBus final : public hal::ServoBus {
 public:
  explicit RecordingBus(std::string name, double max_hz = 100.0) : name_(std::move(name)), max_hz_(max_hz) {}
  hal::Status open() override { return open_status; }
  void close() override {}
  hal::Status set_enabled(bool on) override {
    g_events.push_back(name_ + (on ? " on" : " off"));
    return hal::Status::ok;
  }
  hal::Status write(const hal::ServoFrame&) override { return hal::Status::ok; }
  hal::Status read(hal::ServoFeedback&) override { return hal::Status::unsupported; }
  hal::ServoCapabilities capabilities() const override {
    hal::ServoCapabilities c;
    c.max_update_hz = max_hz_;
    return c;
  }
  hal::BusHealth health() const override { return health_; }
  std::string name() const override { return "recording " + name_; }

  hal::Status open_status = hal::Status::ok;
  hal::BusHealth health_{};

 private:
  std::string name_;
  double max_hz_;
};

// An input whose reads fail, as a vanished GPIO line's do.
class UnreadableInput final : public hal::DigitalIn {
 public:
  hal::Status read(bool& asserted) override {
    asserted = false;
    return hal::Status::io_error;
  }
  bool poll_edge(hal::EdgeEvent&) override { return false; }
};

struct Lines {
  sim::VirtualClock clock;
  RecordingRelay relay;
  RecordingBus a{"a"}, b{"b"};
  sim::SimDigitalIn estop{clock}, reset{clock};
  sim::SimDigitalOut led;
  control::Sculpture s;
  Lines() {
    s.buses = {&a, &b};
    s.bus_names = {"wings", "body"};
    s.power_relay = &relay;
    s.estop = &estop;
    s.reset_button = &reset;
    s.status_led = &led;
    g_events.clear();
  }
};

TEST(SafetyIo, PowerGoesOffRelayFirstAndOnRelayLastAndOpenLeavesItOff) {
  Lines l;
  control::SafetyIo io(l.s);
  std::string error;
  ASSERT_TRUE(io.open(0.01, error)) << error;
  // Whatever a previous program left on is switched off, the relay first.
  EXPECT_EQ(g_events, (std::vector<std::string>{"relay open", "a off", "b off"}));
  EXPECT_FALSE(io.power());
  g_events.clear();
  io.set_power(true);
  EXPECT_EQ(g_events, (std::vector<std::string>{"a on", "b on", "relay closed"}));
  g_events.clear();
  io.set_power(true);
  EXPECT_TRUE(g_events.empty()) << "nothing when it is on already";
  io.set_power(false);
  EXPECT_EQ(g_events, (std::vector<std::string>{"relay open", "a off", "b off"}));
  EXPECT_FALSE(io.power());
}

TEST(SafetyIo, AnUnreadableEstopCountsAsPressedAndAPressOrARequestLatches) {
  Lines l;
  control::SafetyIo io(l.s);
  control::SupervisorInputs quiet;
  io.sample(quiet);
  EXPECT_FALSE(quiet.estop_edge);
  EXPECT_FALSE(quiet.estop_asserted);
  l.estop.press();
  control::SupervisorInputs pressed;
  io.sample(pressed);
  EXPECT_TRUE(pressed.estop_edge);
  EXPECT_TRUE(pressed.estop_asserted);
  l.estop.release();
  io.request_estop();  // SIGUSR1
  control::SupervisorInputs requested;
  io.sample(requested);
  EXPECT_TRUE(requested.estop_edge);
  EXPECT_FALSE(requested.estop_asserted);
  control::SupervisorInputs once;
  io.sample(once);
  EXPECT_FALSE(once.estop_edge) << "a request is taken once";

  UnreadableInput broken;
  l.s.estop = &broken;
  control::SupervisorInputs unreadable;
  io.sample(unreadable);
  EXPECT_TRUE(unreadable.estop_asserted) << "an e-stop that cannot be read is held";
}

TEST(SafetyIo, TheResetButtonIsReadInTheSampleAndCounted) {
  Lines l;
  control::SafetyIo io(l.s);
  l.reset.press();
  l.reset.release();
  l.reset.press();
  l.reset.release();
  control::SupervisorInputs in;
  io.sample(in);
  EXPECT_TRUE(in.reset);
  EXPECT_EQ(io.reset_presses(), 2) << "both presses counted, one reset for the tick";
  control::SupervisorInputs next;
  io.sample(next);
  EXPECT_FALSE(next.reset);
  io.request_reset();  // SIGUSR2
  control::SupervisorInputs requested;
  io.sample(requested);
  EXPECT_TRUE(requested.reset);
  EXPECT_EQ(io.reset_presses(), 2);
}

TEST(SafetyIo, TheLedShowsTheStatesPatternAndIsWrittenOnlyWhenItChanges) {
  Lines l;
  control::SafetyIo io(l.s);
  io.show(control::SafetyState::running, control::StopReason::none, 0.0);
  EXPECT_TRUE(l.led.asserted());
  EXPECT_EQ(io.led(), control::LedState::running);
  const int writes = l.led.changes();
  for (int i = 1; i < 100; ++i) io.show(control::SafetyState::running, control::StopReason::none, i * 0.01);
  EXPECT_EQ(l.led.changes(), writes) << "a steady light is written once";
  // The e-stop's 10 Hz flash: on and off within a tenth of a second.
  io.show(control::SafetyState::estop, control::StopReason::none, 1.00);
  const bool first = l.led.asserted();
  io.show(control::SafetyState::estop, control::StopReason::none, 1.05);
  EXPECT_NE(l.led.asserted(), first);
  EXPECT_EQ(io.led(), control::LedState::estop);
}

TEST(SafetyIo, OpenNamesTheBusThatFailsOrCannotKeepUp) {
  {
    Lines l;
    l.b.open_status = hal::Status::timeout;
    control::SafetyIo io(l.s);
    std::string error;
    EXPECT_FALSE(io.open(0.01, error));
    EXPECT_NE(error.find("cannot open bus \"body\" (recording b): timeout. Fix: check its cable"), std::string::npos)
        << error;
  }
  {
    Lines l;
    control::SafetyIo io(l.s);
    std::string error;
    EXPECT_FALSE(io.open(0.005, error)) << "200 frames/s asked of buses that take 100";
    EXPECT_NE(error.find("[loop] period_s = 0.005 s asks bus \"wings\" for 200 frames/s, more than the 100.0 it can "
                         "take. Fix: raise period_s to at least 0.01 s"),
              std::string::npos)
        << error;
    EXPECT_TRUE(g_events.empty()) << "nothing was switched before the refusal";
  }
  EXPECT_EQ(control::rate_excess(0.01, 100.0, "x"), std::nullopt) << "exactly the bus's rate is allowed";
}

TEST(SafetyIo, TheFirstBusFailingLongerThanTheTimeoutIsNamed) {
  Lines l;
  control::SafetyIo io(l.s);
  EXPECT_EQ(io.failing_bus(0.1), -1);
  l.b.health_.failing_for_ns = 200'000'000;
  EXPECT_EQ(io.failing_bus(0.1), 1);
  EXPECT_EQ(io.failing_bus(0.3), -1);
  l.a.health_.failing_for_ns = 500'000'000;
  EXPECT_EQ(io.failing_bus(0.1), 0);
}

}  // namespace
