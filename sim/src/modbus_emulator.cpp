#include "papilio/sim/modbus_emulator.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <random>
#include <thread>

namespace papilio::sim {

namespace mb = hal::modbus;

namespace {

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

constexpr std::int64_t kStepNs = 1000000;      // the plants' 1 ms step
constexpr std::uint16_t kClampedBit = 0x0002;  // fault bit: a target outside the servo's travel

enum class Injected { none, silent, drop, exception, delay, corrupt, garbage, disconnect };

}  // namespace

struct ModbusEmulator::Impl {
  struct Board {
    mb::Driver d;
    modbus_mapping_t* map = nullptr;
    std::vector<ServoPlant> plants;
    bool on = false;
    bool tripped = false;
    bool clamped = false;
    std::int64_t last_write_ns = 0;
    std::int64_t plant_ns = 0;
  };

  ModbusEmulatorOptions o;
  modbus_t* ctx = nullptr;
  int listen_fd = -1;
  std::vector<int> clients;
  int capture[2] = {-1, -1};  // a socketpair: replies that get damaged are built into it first
  std::vector<Board> boards;
  std::int64_t start_ns = 0;
  std::int64_t first_request_ns = 0;
  std::mt19937_64 rng;
  std::uniform_real_distribution<double> uniform{0.0, 1.0};
  mutable std::mutex mutex;  // guards stats and the boards' state against stats()/outputs_on()
  ModbusEmulatorStats st;

  explicit Impl(ModbusEmulatorOptions opt) : o(std::move(opt)), rng(o.faults.seed) {
    if (!o.log) o.log = [](const std::string& m) { std::fprintf(stderr, "papilio emulate modbus: %s\n", m.c_str()); };
  }

  ~Impl() {
    for (int fd : clients) ::close(fd);
    if (listen_fd >= 0) ::close(listen_fd);
    if (capture[0] >= 0) ::close(capture[0]);
    if (capture[1] >= 0) ::close(capture[1]);
    if (ctx) {
      if (o.transport == mb::Transport::rtu) modbus_close(ctx);
      modbus_free(ctx);
    }
    for (Board& b : boards)
      if (b.map) modbus_mapping_free(b.map);
  }

  bool make_boards(std::string& error) {
    if (o.boards.empty()) {
      error = "no boards to emulate";
      return false;
    }
    for (const mb::Driver& d : o.boards) {
      const mb::Profile& p = d.profile;
      Board b;
      b.d = d;
      int holding = p.target_register + d.channels;
      if (p.enable == mb::EnableKind::holding_register) holding = std::max(holding, p.enable_address + 1);
      if (p.watchdog_register >= 0) holding = std::max(holding, p.watchdog_register + 1);
      int input = 0;
      if (p.position_register >= 0) input = std::max(input, p.position_register + d.channels);
      if (p.fault_register >= 0) input = std::max(input, p.fault_register + 1);
      if (p.heartbeat_register >= 0) input = std::max(input, p.heartbeat_register + 1);
      const int coils = p.enable == mb::EnableKind::coil ? p.enable_address + 1 : 0;
      b.map = modbus_mapping_new_start_address(0, static_cast<unsigned>(coils), 0, 0, 0, static_cast<unsigned>(holding),
                                               0, static_cast<unsigned>(input));
      if (!b.map) {
        error = fmt::format("cannot allocate the register map: {}", modbus_strerror(errno));
        return false;
      }
      for (int c = 0; c < d.channels; ++c) b.map->tab_registers[p.target_register + c] = p.no_pulse_value;
      if (p.enable == mb::EnableKind::holding_register) b.map->tab_registers[p.enable_address] = p.enable_off;
      b.plants.assign(static_cast<std::size_t>(d.channels), ServoPlant(o.plant, o.start_us));
      boards.push_back(std::move(b));  // ~Impl frees the map
    }
    st.write_registers_by_board.assign(boards.size(), 0);
    return true;
  }

  bool start(std::string& error, int& port) {
    if (!make_boards(error)) return false;
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, capture) != 0) {
      error = fmt::format("socketpair: {}", std::strerror(errno));
      return false;
    }
    if (o.transport == mb::Transport::tcp) {
      ctx = modbus_new_tcp(o.host.c_str(), o.port);
      if (!ctx) {
        error = fmt::format("cannot listen on {}:{}: {}", o.host, o.port, modbus_strerror(errno));
        return false;
      }
      listen_fd = modbus_tcp_listen(ctx, 4);
      if (listen_fd < 0) {
        error = fmt::format("cannot listen on {}:{}: {}. Fix: pick another port, or stop what uses it", o.host, o.port,
                            modbus_strerror(errno));
        return false;
      }
      sockaddr_in addr{};
      socklen_t len = sizeof addr;
      getsockname(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
      port = ntohs(addr.sin_port);
    } else {
      if (boards.size() != 1) {
        error = fmt::format("over RTU one emulator is one board (libmodbus answers a single slave address), but {} "
                            "were asked for. Fix: run one emulator per board on its own line, or use --tcp",
                            boards.size());
        return false;
      }
      const mb::RtuSettings& r = o.rtu;
      ctx = modbus_new_rtu(r.device.c_str(), r.baud, r.parity, r.data_bits, r.stop_bits);
      if (!ctx) {
        error = fmt::format("cannot use {}: {}", r.device, modbus_strerror(errno));
        return false;
      }
      modbus_set_slave(ctx, boards.front().d.unit_id);
      if (modbus_connect(ctx) == -1) {
        error = fmt::format("cannot open {}: {}", r.device, modbus_strerror(errno));
        modbus_free(ctx);
        ctx = nullptr;
        return false;
      }
    }
    modbus_set_byte_timeout(ctx, 0, 100000);
    start_ns = now_ns();
    for (Board& b : boards) b.plant_ns = start_ns;
    return true;
  }

  // --- the boards ---------------------------------------------------------------------------

  bool enable_register_on(const Board& b) const {
    const mb::Profile& p = b.d.profile;
    switch (p.enable) {
      case mb::EnableKind::none: return true;
      case mb::EnableKind::holding_register: return b.map->tab_registers[p.enable_address] == p.enable_on;
      case mb::EnableKind::coil: return b.map->tab_bits[p.enable_address] != 0;
    }
    return false;
  }

  void set_enable_register(Board& b, bool on) {
    const mb::Profile& p = b.d.profile;
    if (p.enable == mb::EnableKind::holding_register)
      b.map->tab_registers[p.enable_address] = on ? p.enable_on : p.enable_off;
    if (p.enable == mb::EnableKind::coil) b.map->tab_bits[p.enable_address] = on ? 1 : 0;
  }

  void step(std::int64_t now) {
    std::lock_guard<std::mutex> lock(mutex);
    for (Board& b : boards) {
      const mb::Profile& p = b.d.profile;
      const int wd = p.watchdog_register >= 0 ? b.map->tab_registers[p.watchdog_register] : 0;
      if (b.on && wd > 0 && now - b.last_write_ns > static_cast<std::int64_t>(wd) * 1000000) {
        b.on = false;
        b.tripped = true;
        set_enable_register(b, false);
        ++st.watchdog_trips;
        o.log(fmt::format("unit {}: watchdog tripped: no write for {} ms; outputs off", b.d.unit_id, wd));
      }
      while (b.plant_ns + kStepNs <= now) {
        b.plant_ns += kStepNs;
        for (int c = 0; c < b.d.channels; ++c) {
          double target = 0.0;
          const bool pulse = mb::decode_position(p, b.map->tab_registers[p.target_register + c], target);
          auto& plant = b.plants[static_cast<std::size_t>(c)];
          if (pulse && (target < o.plant.min_us || target > o.plant.max_us)) b.clamped = true;
          plant.step(1e-3, pulse ? target : plant.position_us(), b.on && pulse);
        }
      }
    }
  }

  void refresh_inputs(Board& b, std::int64_t now) {
    const mb::Profile& p = b.d.profile;
    std::uint16_t* in = b.map->tab_input_registers;
    if (p.fault_register >= 0)
      in[p.fault_register] =
          static_cast<std::uint16_t>((b.tripped ? p.watchdog_fault_bit : 0) | (b.clamped ? kClampedBit : 0));
    if (p.heartbeat_register >= 0)
      in[p.heartbeat_register] = static_cast<std::uint16_t>(((now - start_ns) / kStepNs) & 0xFFFF);
    if (p.position_register >= 0)
      for (int c = 0; c < b.d.channels; ++c)
        in[p.position_register + c] = mb::encode_target(p, b.plants[static_cast<std::size_t>(c)].position_us());
  }

  // After a write was applied to the map: the board acts on its enable register.
  void after_write(Board& b, std::int64_t now) {
    b.last_write_ns = now;
    const bool on = enable_register_on(b);
    if (on && !b.on) {
      b.on = true;
      b.tripped = false;  // switching the outputs on again clears the trip
      b.clamped = false;
    } else if (!on && b.on) {
      b.on = false;
    }
  }

  // --- faults -------------------------------------------------------------------------------

  Injected choose(double t) {
    const ModbusFaults& f = o.faults;
    if (f.silent_at_s >= 0.0 && t >= f.silent_at_s && t < f.silent_at_s + f.silent_for_s) return Injected::silent;
    if (t < f.from_s || t >= f.until_s) return Injected::none;
    const double r = uniform(rng);
    double edge = 0.0;
    auto pick = [&](double rate, std::uint64_t done) {
      edge += rate;
      return r < edge && (f.max_each < 0 || done < static_cast<std::uint64_t>(f.max_each));
    };
    // One roll per request; the kinds take consecutive slices of [0, 1).
    if (pick(f.drop_rate, st.dropped)) return Injected::drop;
    if (r < edge) return Injected::none;
    if (pick(f.exception_rate, st.exceptions)) return Injected::exception;
    if (r < edge) return Injected::none;
    if (pick(f.delay_rate, st.delayed)) return Injected::delay;
    if (r < edge) return Injected::none;
    if (pick(f.corrupt_rate, st.corrupted)) return Injected::corrupt;
    if (r < edge) return Injected::none;
    if (pick(f.garbage_rate, st.garbage)) return Injected::garbage;
    if (r < edge) return Injected::none;
    if (o.transport == mb::Transport::tcp && pick(f.disconnect_rate, st.disconnects)) return Injected::disconnect;
    return Injected::none;
  }

  void send_raw(int fd, const std::uint8_t* data, int n) {
    int done = 0;
    while (done < n) {
      const ssize_t w = o.transport == mb::Transport::tcp
                            ? ::send(fd, data + done, static_cast<std::size_t>(n - done), MSG_NOSIGNAL)
                            : ::write(fd, data + done, static_cast<std::size_t>(n - done));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) return;
      done += static_cast<int>(w);
    }
  }

  // Builds the reply into the capture socketpair (libmodbus sends it to ctx's socket), damages it,
  // and sends the damaged bytes to the peer.
  int reply_damaged(int fd, const std::uint8_t* query, int len, Board& b, bool garbage) {
    modbus_set_socket(ctx, capture[0]);
    const int n = modbus_reply(ctx, query, len, b.map);
    modbus_set_socket(ctx, fd);
    if (n <= 0) return n;
    std::vector<std::uint8_t> buf(static_cast<std::size_t>(n));
    int got = 0;
    while (got < n) {
      const ssize_t r = ::read(capture[1], buf.data() + got, static_cast<std::size_t>(n - got));
      if (r <= 0) break;
      got += static_cast<int>(r);
    }
    if (garbage) {
      for (auto& c : buf) c = static_cast<std::uint8_t>(rng() & 0xFF);
    } else if (o.transport == mb::Transport::rtu) {
      buf[static_cast<std::size_t>(n - 3)] ^= 0x01;  // the last data byte: the CRC no longer matches
    } else {
      buf[0] ^= 0x01;  // the transaction id: the reply no longer matches its request
    }
    send_raw(fd, buf.data(), got);
    return got;
  }

  Board* board_for(int unit) {
    if (o.transport == mb::Transport::rtu) return &boards.front();
    for (Board& b : boards)
      if (b.d.unit_id == unit) return &b;
    // 255 (and 0) on TCP address "the device itself" when there is one board (MBAP unit 0xFF).
    if (boards.size() == 1 && (unit == 0xFF || unit == 0)) return &boards.front();
    return nullptr;
  }

  void close_client(int fd) {
    ::close(fd);
    clients.erase(std::remove(clients.begin(), clients.end(), fd), clients.end());
  }

  // One request. Returns false when the connection was closed.
  bool handle(int fd, const std::uint8_t* query, int len) {
    const std::int64_t now = now_ns();
    const int hdr = modbus_get_header_length(ctx);
    const int unit = query[hdr - 1];
    const int fc = query[hdr];
    const bool write = fc == 0x05 || fc == 0x06 || fc == 0x0F || fc == 0x10 || fc == 0x17;
    Board* b = board_for(unit);
    Injected fault;
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (first_request_ns == 0) first_request_ns = now;
      ++st.requests;
      st.rx_bytes += static_cast<std::uint64_t>(len);
      switch (fc) {
        case 0x03: ++st.read_holding; break;
        case 0x04: ++st.read_input; break;
        case 0x05: ++st.write_coil; break;
        case 0x06: ++st.write_register; break;
        case 0x0F: ++st.write_coils; break;
        case 0x10: {
          ++st.write_registers;
          const int qty = (query[hdr + 3] << 8) | query[hdr + 4];
          st.write_registers_min = st.write_registers_min == 0 ? qty : std::min(st.write_registers_min, qty);
          st.write_registers_max = std::max(st.write_registers_max, qty);
          if (b) ++st.write_registers_by_board[static_cast<std::size_t>(b - boards.data())];
          break;
        }
        default: ++st.other_functions; break;
      }
      if (!b) {
        ++st.unknown_unit;
        const int n = modbus_reply_exception(ctx, query, MODBUS_EXCEPTION_GATEWAY_TARGET);
        if (n > 0) st.tx_bytes += static_cast<std::uint64_t>(n);
        return true;
      }
      fault = choose(static_cast<double>(now - first_request_ns) * 1e-9);
      switch (fault) {
        case Injected::silent: ++st.silenced; return true;
        case Injected::drop: ++st.dropped; return true;
        case Injected::disconnect: ++st.disconnects; break;
        case Injected::exception: ++st.exceptions; break;
        case Injected::delay: ++st.delayed; break;
        case Injected::corrupt: ++st.corrupted; break;
        case Injected::garbage: ++st.garbage; break;
        case Injected::none: break;
      }
    }
    if (fault == Injected::disconnect) {
      close_client(fd);
      return false;
    }
    if (fault == Injected::exception) {
      const int n = modbus_reply_exception(ctx, query, static_cast<unsigned>(o.faults.exception_code));
      std::lock_guard<std::mutex> lock(mutex);
      if (n > 0) st.tx_bytes += static_cast<std::uint64_t>(n);
      return true;
    }
    std::int64_t at = now;
    if (fault == Injected::delay) {
      std::this_thread::sleep_for(std::chrono::nanoseconds(static_cast<std::int64_t>(o.faults.delay_s * 1e9)));
      at = now_ns();
      step(at);
    }
    std::lock_guard<std::mutex> lock(mutex);
    refresh_inputs(*b, at);
    const int n = fault == Injected::corrupt || fault == Injected::garbage
                      ? reply_damaged(fd, query, len, *b, fault == Injected::garbage)
                      : modbus_reply(ctx, query, len, b->map);
    if (n > 0) {
      ++st.replies;
      st.tx_bytes += static_cast<std::uint64_t>(n);
    }
    if (write) after_write(*b, at);
    return true;
  }

  void serve_fd(int fd) {
    modbus_set_socket(ctx, fd);
    std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH > MODBUS_RTU_MAX_ADU_LENGTH ? MODBUS_TCP_MAX_ADU_LENGTH
                                                                             : MODBUS_RTU_MAX_ADU_LENGTH];
    const int rc = modbus_receive(ctx, query);
    if (rc > 0) {
      handle(fd, query, rc);
      return;
    }
    if (rc == 0) return;  // RTU: a request for another slave address
    const int err = errno;
    if (o.transport == mb::Transport::tcp) {
      // A closed connection (ECONNRESET), or a TCP stream that lost its framing: drop it.
      if (err != ECONNRESET) {
        std::lock_guard<std::mutex> lock(mutex);
        ++st.bad_requests;
      }
      close_client(fd);
    } else {
      std::lock_guard<std::mutex> lock(mutex);
      ++st.bad_requests;
      modbus_flush(ctx);
    }
  }

  void run(const std::atomic<bool>& stop, double duration_s) {
    std::vector<pollfd> fds;
    while (!stop.load(std::memory_order_relaxed)) {
      const std::int64_t now = now_ns();
      step(now);
      if (duration_s > 0.0 && static_cast<double>(now - start_ns) * 1e-9 >= duration_s) break;
      fds.clear();
      if (o.transport == mb::Transport::tcp) {
        fds.push_back({listen_fd, POLLIN, 0});
        for (int fd : clients) fds.push_back({fd, POLLIN, 0});
      } else {
        fds.push_back({modbus_get_socket(ctx), POLLIN, 0});
      }
      const int r = ::poll(fds.data(), fds.size(), 1);
      if (r <= 0) continue;
      if (o.transport == mb::Transport::rtu) {
        if (fds[0].revents & POLLIN) serve_fd(fds[0].fd);
        else if (fds[0].revents & (POLLHUP | POLLERR)) std::this_thread::sleep_for(std::chrono::milliseconds(1));
        continue;
      }
      for (std::size_t i = 1; i < fds.size(); ++i)
        if (fds[i].revents & (POLLIN | POLLHUP | POLLERR)) serve_fd(fds[i].fd);
      if (fds[0].revents & POLLIN) {
        int server = listen_fd;
        const int fd = modbus_tcp_accept(ctx, &server);
        if (fd >= 0) {
          const int one = 1;
          setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
          clients.push_back(fd);
          std::lock_guard<std::mutex> lock(mutex);
          ++st.connections;
        }
      }
    }
  }
};

ModbusEmulator::ModbusEmulator(ModbusEmulatorOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {}

ModbusEmulator::~ModbusEmulator() = default;

bool ModbusEmulator::start(std::string& error) { return impl_->start(error, port_); }

std::string ModbusEmulator::where() const {
  const ModbusEmulatorOptions& o = impl_->o;
  if (o.transport == mb::Transport::tcp) return fmt::format("tcp {}:{}", o.host, port_);
  return fmt::format("rtu {} {} {}{}{}", o.rtu.device, o.rtu.baud, o.rtu.data_bits, o.rtu.parity, o.rtu.stop_bits);
}

void ModbusEmulator::run(const std::atomic<bool>& stop, double duration_s) { impl_->run(stop, duration_s); }

ModbusEmulatorStats ModbusEmulator::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->st;
}

std::string ModbusEmulator::stats_line() const {
  const ModbusEmulatorStats s = stats();
  std::string per;
  for (std::size_t i = 0; i < s.write_registers_by_board.size(); ++i)
    per += fmt::format(" unit{}_write_registers={}", impl_->boards[i].d.unit_id, s.write_registers_by_board[i]);
  return fmt::format(
      "requests={} replies={} rx_bytes={} tx_bytes={} read_holding={} read_input={} write_coil={} write_register={} "
      "write_coils={} write_registers={} write_registers_min={} write_registers_max={} other_functions={} dropped={} "
      "delayed={} corrupted={} exceptions={} garbage={} disconnects={} silenced={} watchdog_trips={} connections={} "
      "unknown_unit={} bad_requests={}{}",
      s.requests, s.replies, s.rx_bytes, s.tx_bytes, s.read_holding, s.read_input, s.write_coil, s.write_register,
      s.write_coils, s.write_registers, s.write_registers_min, s.write_registers_max, s.other_functions, s.dropped,
      s.delayed, s.corrupted, s.exceptions, s.garbage, s.disconnects, s.silenced, s.watchdog_trips, s.connections,
      s.unknown_unit, s.bad_requests, per);
}

bool ModbusEmulator::outputs_on(std::size_t board) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->boards.at(board).on;
}

double ModbusEmulator::position_us(std::size_t board, int channel) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->boards.at(board).plants.at(static_cast<std::size_t>(channel)).position_us();
}

}  // namespace papilio::sim

namespace papilio::sim {

std::uint16_t ModbusEmulator::holding_register(std::size_t board, int address) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  const modbus_mapping_t* m = impl_->boards.at(board).map;
  return address >= 0 && address < m->nb_registers ? m->tab_registers[address] : 0;
}

std::uint16_t ModbusEmulator::input_register(std::size_t board, int address) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  auto& b = const_cast<Impl&>(*impl_).boards.at(board);
  const_cast<Impl&>(*impl_).refresh_inputs(b, now_ns());
  const modbus_mapping_t* m = b.map;
  return address >= 0 && address < m->nb_input_registers ? m->tab_input_registers[address] : 0;
}

}  // namespace papilio::sim
