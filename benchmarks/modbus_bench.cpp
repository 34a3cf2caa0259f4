// Modbus frames per second over TCP loopback, against papilio's emulator (in this process, on its
// own thread, on a free port): through the whole papilio stack (ModbusServoBus: mailbox, bus
// thread, libmodbus) next to a bare libmodbus loop of the same requests, in the same run. At the
// end: the ratio (target >= 0.9) and the wire bytes per tick.
//
//   build/bin/modbus_bench
//
// The machine may be shared: besides Google Benchmark's runs (one after the other), the ratio is
// measured in interleaved rounds and the median reported, which a busy neighbour disturbs less.
// Each Google Benchmark run lasts 2 s unless --benchmark_min_time says otherwise (a loopback rate
// needs that long to settle); --rounds=N (default 10, 0 for none) and --round_ms=M (default 300)
// set the interleaved rounds. Then the skew between six buses in one tick, p99 (issue 18): six
// buses at 100 Hz for --skew_ms=M (default 5000, 0 for none). The smoke test
// (benchmarks/CMakeLists.txt) runs it briefly:
//   build/bin/modbus_bench --benchmark_min_time=0.05 --rounds=2 --round_ms=50 --skew_ms=300
#include <benchmark/benchmark.h>
#include <modbus/modbus.h>
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "papilio/control/bus_skew.hpp"
#include "papilio/hal/clock.hpp"
#include "papilio/hal/modbus/modbus_servo_bus.hpp"
#include "papilio/sim/modbus_emulator.hpp"

namespace {

namespace mb = papilio::hal::modbus;
constexpr int kChannels = 10;

// Placement: the board is a device of its own, so the emulator gets a core of its own; the host
// side (the bare loop, or papilio's producer and bus thread) gets the other. With fewer than two
// cores nothing is pinned.
constexpr int kBoardCpu = 1, kHostCpu = 0;
void pin_to(int cpu) {
  if (std::thread::hardware_concurrency() < 2) return;
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}
// While the bare loop runs, a thread yields on the host core the way papilio's producer does, so
// both measurements see the same CPU (the core never idles between requests in either).
class Companion {
 public:
  Companion()
      : thread_([this] {
          pin_to(kHostCpu);
          while (!stop_.load(std::memory_order_relaxed)) sched_yield();
        }) {}
  ~Companion() {
    stop_ = true;
    thread_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

void unpin() {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (unsigned c = 0; c < std::thread::hardware_concurrency(); ++c) CPU_SET(c, &set);
  pthread_setaffinity_np(pthread_self(), sizeof set, &set);
}

// The board, served for the whole run.
struct Board {
  papilio::sim::ModbusEmulator emulator;
  std::atomic<bool> stop{false};
  std::thread thread;
  Board() : emulator(options()) {
    std::string error;
    if (!emulator.start(error)) {
      std::fprintf(stderr, "modbus_bench: %s\n", error.c_str());
      std::exit(1);
    }
    thread = std::thread([this] {
      pin_to(kBoardCpu);
      emulator.run(stop);
    });
  }
  ~Board() {
    stop = true;
    thread.join();
  }
  static papilio::sim::ModbusEmulatorOptions options() {
    papilio::sim::ModbusEmulatorOptions o;
    o.port = 0;
    mb::Driver d;
    d.unit_id = 1;
    d.channels = kChannels;
    o.boards.push_back(d);
    o.log = [](const std::string&) {};
    return o;
  }
};

Board& board() {
  static Board b;
  return b;
}

struct Result {
  double frames_per_s = 0.0;
  double bytes_per_frame = 0.0;
};
std::map<std::string, Result>& results() {
  static std::map<std::string, Result> r;
  return r;
}

mb::BusConfig bus_config(bool feedback) {
  mb::BusConfig c;
  c.name = "bench";
  c.transport = mb::Transport::tcp;
  c.tcp.port = board().emulator.port();
  c.watchdog_s = 5.0;
  mb::Driver d;
  d.unit_id = 1;
  d.channels = kChannels;
  if (!feedback) d.profile.position_register = d.profile.fault_register = d.profile.heartbeat_register = -1;
  c.drivers.push_back(d);
  return c;
}

void record(benchmark::State& state, const std::string& name, std::uint64_t frames, double seconds,
            const papilio::sim::ModbusEmulatorStats& before) {
  const auto after = board().emulator.stats();
  Result r;
  r.frames_per_s = static_cast<double>(frames) / seconds;
  r.bytes_per_frame = static_cast<double>((after.rx_bytes + after.tx_bytes) - (before.rx_bytes + before.tx_bytes)) /
                      static_cast<double>(std::max<std::uint64_t>(frames, 1));
  results()[name] = r;
  state.counters["frames_per_s"] = r.frames_per_s;
  state.counters["wire_bytes_per_frame"] = r.bytes_per_frame;
  state.SetItemsProcessed(static_cast<std::int64_t>(frames));
}

// The floor: one thread, libmodbus calls back to back (write 10 registers; with feedback, then
// read the 12 feedback registers), as fast as the emulator answers.
void BM_BareLibmodbus(benchmark::State& state) {
  const bool feedback = state.range(0) != 0;
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", board().emulator.port());
  modbus_set_slave(ctx, 1);
  if (modbus_connect(ctx) != 0) {
    state.SkipWithError("cannot connect to the emulator");
    modbus_free(ctx);
    return;
  }
  std::uint16_t regs[kChannels], in[2 + kChannels];
  std::uint64_t frames = 0;
  pin_to(kHostCpu);
  Companion companion;
  const auto before = board().emulator.stats();
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    for (int c = 0; c < kChannels; ++c)
      regs[c] = static_cast<std::uint16_t>(1000 + (frames + static_cast<std::uint64_t>(c)) % 1000);
    if (modbus_write_registers(ctx, 0, kChannels, regs) != kChannels) state.SkipWithError("write failed");
    if (feedback && modbus_read_input_registers(ctx, 0, 2 + kChannels, in) != 2 + kChannels)
      state.SkipWithError("read failed");
    ++frames;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  record(state, feedback ? "bare+fb" : "bare", frames, s, before);
  unpin();
  modbus_close(ctx);
  modbus_free(ctx);
}
BENCHMARK(BM_BareLibmodbus)->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMicrosecond);

// The whole papilio stack: write() into the latest-frame mailbox as a control loop would, the bus
// thread sending each frame it takes. The producer hands over the next frame as soon as the bus
// thread has taken the previous one, so the wire never idles for want of a frame: what is measured
// is the rate the stack sustains. Producer and bus thread share the host core; the producer yields
// it whenever the bus thread can run.
void BM_PapilioModbusServoBus(benchmark::State& state) {
  const bool feedback = state.range(0) != 0;
  pin_to(kHostCpu);  // the bus thread, started by open(), inherits this
  mb::ModbusServoBus bus(bus_config(feedback));
  const auto opened = bus.open();
  if (opened != papilio::hal::Status::ok) {
    state.SkipWithError(bus.open_error().c_str());
    return;
  }
  bus.set_enabled(true);
  papilio::hal::ServoFrame f;
  f.count = kChannels;
  const auto before = board().emulator.stats();
  const std::uint64_t ok0 = bus.health().frames_ok;
  std::uint64_t k = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    for (int c = 0; c < kChannels; ++c)
      f.pulse_us[static_cast<std::size_t>(c)] =
          1000.0 + static_cast<double>((k + static_cast<std::uint64_t>(c)) % 1000);
    while (bus.frame_pending()) sched_yield();  // the bus thread runs whenever it can
    bus.write(f);
    ++k;
  }
  while (bus.frame_pending()) sched_yield();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::uint64_t frames = bus.health().frames_ok - ok0;
  record(state, feedback ? "papilio+fb" : "papilio", frames, s, before);
  state.counters["dropped"] = static_cast<double>(bus.health().dropped_frames);
  bus.close();
  unpin();
}
BENCHMARK(BM_PapilioModbusServoBus)->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace

namespace {

// The ratio, robust to a busy machine: rounds of 0.3 s of the bare loop then 0.3 s of the papilio
// stack, back to back, each round giving a ratio; the median of the rounds is reported.
struct Interleaved {
  double median_ratio = 0.0, bare_hz = 0.0, papilio_hz = 0.0;
  std::string error;  ///< set when the run could not start
};

Interleaved interleave(bool feedback, int rounds, int round_ms) {
  const auto round = std::chrono::milliseconds(round_ms);
  modbus_t* ctx = modbus_new_tcp("127.0.0.1", board().emulator.port());
  modbus_set_slave(ctx, 1);
  if (modbus_connect(ctx) != 0) {
    modbus_free(ctx);
    return {0, 0, 0, "cannot connect to the emulator"};
  }
  pin_to(kHostCpu);
  mb::ModbusServoBus bus(bus_config(feedback));
  if (bus.open() != papilio::hal::Status::ok) {
    unpin();
    modbus_close(ctx);
    modbus_free(ctx);
    return {0, 0, 0, bus.open_error()};
  }
  bus.set_enabled(true);
  std::vector<double> ratios, bare, stack;
  std::uint16_t regs[kChannels] = {}, in[2 + kChannels];
  papilio::hal::ServoFrame f;
  f.count = kChannels;
  f.pulse_us.fill(1500.0);
  using clk = std::chrono::steady_clock;
  for (int r = 0; r < rounds; ++r) {
    std::uint64_t n = 0;
    auto companion = std::make_unique<Companion>();
    auto t0 = clk::now();
    while (clk::now() - t0 < round) {
      regs[0] = static_cast<std::uint16_t>(1000 + n % 1000);
      modbus_write_registers(ctx, 0, kChannels, regs);
      if (feedback) modbus_read_input_registers(ctx, 0, 2 + kChannels, in);
      ++n;
    }
    bare.push_back(static_cast<double>(n) / std::chrono::duration<double>(clk::now() - t0).count());
    companion.reset();
    const std::uint64_t ok0 = bus.health().frames_ok;
    t0 = clk::now();
    while (clk::now() - t0 < round) {
      f.pulse_us[0] = 1000.0 + static_cast<double>(n++ % 1000);
      while (bus.frame_pending()) sched_yield();
      bus.write(f);
    }
    while (bus.frame_pending()) sched_yield();
    stack.push_back(static_cast<double>(bus.health().frames_ok - ok0) /
                    std::chrono::duration<double>(clk::now() - t0).count());
    ratios.push_back(stack.back() / bare.back());
  }
  bus.close();
  unpin();
  modbus_close(ctx);
  modbus_free(ctx);
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  return {median(ratios), median(bare), median(stack), {}};
}

// The skew between buses in one tick (issue 18): six ModbusServoBus, each with its own bus thread
// and its own connection to one emulator (a board per unit id, a thread per connection), fed one
// frame a tick at 100 Hz in real time as the control loop feeds them, through control::BusSkew.
// Nothing is pinned: the threads go where the scheduler puts them, as in a run, at SCHED_FIFO 50
// (run's default priority, which its bus threads inherit) where the system grants it.
struct Skew {
  std::string summary, error;
  std::int64_t p99_ns = 0;
  bool realtime = false;  ///< SCHED_FIFO was granted
};

Skew six_bus_skew(int duration_ms) {
  constexpr int kSkewBuses = 6, kSkewChannels = 4;
  constexpr std::int64_t kPeriodNs = 10000000;
  unpin();
  sched_param fifo{};
  fifo.sched_priority = 50;
  const bool realtime = sched_setscheduler(0, SCHED_FIFO, &fifo) == 0;  // the threads started below inherit it
  struct Restore {
    bool on;
    ~Restore() {
      sched_param other{};
      if (on) sched_setscheduler(0, SCHED_OTHER, &other);
    }
  } restore{realtime};
  papilio::sim::ModbusEmulatorOptions o;
  o.port = 0;
  for (int b = 0; b < kSkewBuses; ++b) {
    mb::Driver d;
    d.unit_id = b + 1;
    d.channels = kSkewChannels;
    o.boards.push_back(d);
  }
  o.log = [](const std::string&) {};
  papilio::sim::ModbusEmulator emulator(o);
  Skew out;
  out.realtime = realtime;
  if (!emulator.start(out.error)) return out;
  std::atomic<bool> stop{false};
  std::thread serve([&] { emulator.run(stop); });
  std::vector<std::unique_ptr<mb::ModbusServoBus>> buses;
  for (int b = 0; b < kSkewBuses && out.error.empty(); ++b) {
    mb::BusConfig c;
    c.name = "skew" + std::to_string(b);
    c.tcp.port = emulator.port();
    c.watchdog_s = 5.0;
    mb::Driver d;
    d.unit_id = b + 1;
    d.channels = kSkewChannels;
    c.drivers.push_back(d);  // with feedback, as a run reads it
    buses.push_back(std::make_unique<mb::ModbusServoBus>(c));
    if (buses.back()->open() != papilio::hal::Status::ok) out.error = buses.back()->open_error();
    else buses.back()->set_enabled(true);
  }
  if (out.error.empty()) {
    papilio::control::BusSkew skew(kSkewBuses, 64);
    auto wire_time_of = [&](std::size_t b, std::int64_t t) { return buses[b]->wire_time(t); };
    papilio::hal::MonotonicClock clock;
    papilio::hal::ServoFrame frame;
    frame.count = kSkewChannels;
    const std::int64_t ticks = std::max<std::int64_t>(1, duration_ms * 1000000LL / kPeriodNs);
    const std::int64_t start = clock.now_ns() + kPeriodNs;
    for (std::int64_t t = 0; t < ticks; ++t) {
      clock.sleep_until(start + t * kPeriodNs);
      frame.tick = t;
      for (int ch = 0; ch < kSkewChannels; ++ch)
        frame.pulse_us[static_cast<std::size_t>(ch)] = 1500.0 + static_cast<double>((t * 7 + ch) % 200);
      for (auto& bus : buses) bus->write(frame);
      skew.observe(t, wire_time_of);
    }
    clock.sleep_until(clock.now_ns() + 10 * kPeriodNs);
    skew.observe(ticks - 1, wire_time_of);
    out.summary = skew.summary();
    out.p99_ns = skew.skew().percentile(0.99);
  }
  for (auto& bus : buses) bus->close();
  stop = true;
  serve.join();
  return out;
}

struct Options {
  int rounds = 10, round_ms = 300;
  int skew_ms = 5000;    ///< --skew_ms: how long the six buses run for the skew (0: not at all)
  bool listing = false;  ///< --benchmark_list_tests: names only, no runs
};

// Takes this program's own flags out of argv (Google Benchmark rejects flags it does not know) and
// gives its runs 2 s each unless --benchmark_min_time is there. False, with a message, on a bad one.
bool parse_flags(int& argc, char** argv, std::vector<char*>& args, Options& o) {
  static char default_min_time[] = "--benchmark_min_time=2";
  bool min_time = false;
  auto number = [](const std::string& text, int lo, int hi, int& out) {
    char* end = nullptr;
    const long v = std::strtol(text.c_str(), &end, 10);
    if (text.empty() || *end != '\0' || v < lo || v > hi) return false;
    out = static_cast<int>(v);
    return true;
  };
  args.assign(argv, argv + 1);
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--rounds=", 0) == 0) {
      if (!number(a.substr(9), 0, 1000, o.rounds)) {
        std::fprintf(stderr, "modbus_bench: %s: want a whole number of rounds, 0 to 1000\n", argv[i]);
        return false;
      }
    } else if (a.rfind("--round_ms=", 0) == 0) {
      if (!number(a.substr(11), 1, 60000, o.round_ms)) {
        std::fprintf(stderr, "modbus_bench: %s: want milliseconds, 1 to 60000\n", argv[i]);
        return false;
      }
    } else if (a.rfind("--skew_ms=", 0) == 0) {
      if (!number(a.substr(10), 0, 600000, o.skew_ms)) {
        std::fprintf(stderr, "modbus_bench: %s: want milliseconds, 0 to 600000\n", argv[i]);
        return false;
      }
    } else {
      min_time = min_time || a.rfind("--benchmark_min_time", 0) == 0;
      o.listing = o.listing || a == "--benchmark_list_tests" || a == "--benchmark_list_tests=true";
      args.push_back(argv[i]);
    }
  }
  if (!min_time) args.insert(args.begin() + 1, default_min_time);
  argc = static_cast<int>(args.size());
  args.push_back(nullptr);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  std::vector<char*> args;
  if (!parse_flags(argc, argv, args, opt)) return 1;
  benchmark::Initialize(&argc, args.data());
  if (benchmark::ReportUnrecognizedArguments(argc, args.data())) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (opt.listing) return 0;
  auto& r = results();
  std::printf("\nModbus TCP loopback, one board of %d channels (papilio's emulator):\n", kChannels);
  for (const auto& [stack, bare] :
       {std::pair<std::string, std::string>{"papilio", "bare"}, {"papilio+fb", "bare+fb"}}) {
    if (!r.count(stack) || !r.count(bare)) continue;
    std::printf("  %-11s %8.0f frames/s   bare libmodbus %8.0f frames/s   ratio %.3f   wire %.0f bytes a tick "
                "(bare: %.0f)\n",
                stack.c_str(), r[stack].frames_per_s, r[bare].frames_per_s,
                r[stack].frames_per_s / r[bare].frames_per_s, r[stack].bytes_per_frame, r[bare].bytes_per_frame);
  }
  int code = 0;
  for (const bool fb : {false, true}) {
    if (opt.rounds == 0) break;
    const Interleaved i = interleave(fb, opt.rounds, opt.round_ms);
    if (!i.error.empty()) {
      std::fprintf(stderr, "modbus_bench: interleaved rounds%s: %s\n", fb ? " (with feedback)" : "", i.error.c_str());
      code = 1;
      continue;
    }
    std::printf("  interleaved, %d rounds of %g s each%s: papilio %.0f frames/s, bare %.0f frames/s, median ratio "
                "%.3f\n",
                opt.rounds, opt.round_ms * 1e-3, fb ? " (with feedback)" : "", i.papilio_hz, i.bare_hz, i.median_ratio);
  }
  if (opt.skew_ms > 0) {
    const Skew k = six_bus_skew(opt.skew_ms);
    if (!k.error.empty()) {
      std::fprintf(stderr, "modbus_bench: six buses: %s\n", k.error.c_str());
      code = 1;
    } else {
      std::printf("  skew between 6 buses in one tick, 100 Hz for %g s: p99 %.0f µs (%s)%s\n", opt.skew_ms * 1e-3,
                  static_cast<double>(k.p99_ns) * 1e-3, k.summary.c_str(),
                  k.realtime ? ", SCHED_FIFO 50" : ", no real-time priority (run as root for SCHED_FIFO)");
    }
  }
  const mb::WireBudget rtu = [] {
    mb::BusConfig c = bus_config(true);
    c.transport = mb::Transport::rtu;
    return mb::wire_budget(c);
  }();
  std::printf("  RTU at 115200 baud 8E1, same frame: %d bytes a tick, %.2f ms, %.1f frames/s (computed)\n",
              rtu.request_bytes + rtu.response_bytes, rtu.seconds_per_frame * 1e3, rtu.computed_hz);
  std::fflush(stdout);
  return code;
}
