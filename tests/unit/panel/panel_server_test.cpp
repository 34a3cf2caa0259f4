// The panel's server over loopback (firmware-host/panel/src/panel_server.cpp): the page's files and
// nothing else, the WebSocket's JSON-RPC, the token and origin checks, max_clients, and a client
// that never reads: it is dropped and closed while the loop's side of the panel (PanelLink's calls:
// publish_status, take_controls) and telemetry's on_sample carry on, counted, never waiting on it.
#include <arpa/inet.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <thread>

#include "papilio/panel/panel_server.hpp"

namespace {

using namespace papilio::panel;
using namespace std::chrono_literals;
using nlohmann::json;

// A WebSocket client written out by hand, so a test can do what no library would: never read,
// send a frame over the limit, speak before the handshake is done.
class RawClient {
 public:
  RawClient(int port, const std::string& query = "", const std::string& extra_headers = "", int rcvbuf = 0) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    if (rcvbuf > 0) ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return;
    const std::string req =
        fmt::format("GET /rpc{} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n{}\r\n",
                    query, port, extra_headers);
    write_all(req);
    // The response's head, byte by byte so nothing after it is taken.
    while (head_.find("\r\n\r\n") == std::string::npos) {
      char c;
      if (!read_some(&c, 1, 3000)) break;
      head_ += c;
    }
  }
  ~RawClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  /// The HTTP status of the handshake's answer (101 when upgraded).
  int status() const { return head_.size() > 12 ? std::atoi(head_.c_str() + 9) : 0; }
  const std::string& head() const { return head_; }

  /// One masked frame, as a client must send it.
  void send(const std::string& payload, int opcode = 1) {
    std::string f;
    f += static_cast<char>(0x80 | opcode);
    const std::size_t n = payload.size();
    if (n < 126) {
      f += static_cast<char>(0x80 | n);
    } else if (n < 65536) {
      f += static_cast<char>(0x80 | 126);
      f += static_cast<char>(n >> 8);
      f += static_cast<char>(n & 0xff);
    } else {
      f += static_cast<char>(0x80 | 127);
      for (int i = 7; i >= 0; --i) f += static_cast<char>((static_cast<std::uint64_t>(n) >> (8 * i)) & 0xff);
    }
    const char mask[4] = {0x12, 0x34, 0x56, 0x78};
    f.append(mask, 4);
    for (std::size_t i = 0; i < n; ++i) f += static_cast<char>(payload[i] ^ mask[i % 4]);
    write_all(f);
  }
  json call(const std::string& method, const json& params = nullptr, int id = 1) {
    json r = {{"jsonrpc", "2.0"}, {"method", method}, {"id", id}};
    if (!params.is_null()) r["params"] = params;
    send(r.dump());
    return next_reply(id);
  }
  /// The next text frame (skipping pushes unless `pushes`); nullopt on close or after `ms`.
  std::optional<std::string> frame(int ms = 3000) {
    unsigned char h[2];
    if (!read_some(h, 2, ms)) return std::nullopt;
    std::uint64_t n = h[1] & 0x7f;
    if (n == 126 || n == 127) {
      unsigned char e[8];
      const int k = n == 126 ? 2 : 8;
      if (!read_some(e, k, ms)) return std::nullopt;
      n = 0;
      for (int i = 0; i < k; ++i) n = (n << 8) | e[i];
    }
    std::string data(n, '\0');
    if (n > 0 && !read_some(data.data(), n, ms)) return std::nullopt;
    if ((h[0] & 0x0f) == 8) return std::nullopt;  // close
    return data;
  }
  json next_reply(int id) {
    for (int i = 0; i < 200; ++i) {
      auto f = frame();
      if (!f) return nullptr;
      json j = json::parse(*f, nullptr, false);
      if (j.is_object() && j.contains("id") && j["id"] == id) return j;
    }
    return nullptr;
  }
  /// The next notify_update.
  json next_update() {
    for (int i = 0; i < 200; ++i) {
      auto f = frame();
      if (!f) return nullptr;
      json j = json::parse(*f, nullptr, false);
      if (j.is_object() && j.value("method", "") == "notify_update") return j;
    }
    return nullptr;
  }
  /// True once the server has closed the connection (reading everything it sent until then).
  bool closed_within(int ms) {
    char buf[65536];
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) return true;
    }
    return false;
  }

 private:
  void write_all(const std::string& s) {
    std::size_t off = 0;
    while (off < s.size()) {
      const ssize_t n = ::send(fd_, s.data() + off, s.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;
      off += static_cast<std::size_t>(n);
    }
  }
  bool read_some(void* out, std::size_t n, int ms) {
    auto* p = static_cast<char*>(out);
    std::size_t got = 0;
    while (got < n) {
      pollfd pf{fd_, POLLIN, 0};
      if (::poll(&pf, 1, ms) <= 0) return false;
      const ssize_t k = ::recv(fd_, p + got, n - got, 0);
      if (k <= 0) return false;
      got += static_cast<std::size_t>(k);
    }
    return true;
  }
  int fd_ = -1;
  std::string head_;
};

std::string http_get(int port, const std::string& path, const std::string& headers = "") {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return {};
  const std::string req =
      fmt::format("GET {} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n{}\r\n", path, headers);
  (void)::send(fd, req.data(), req.size(), MSG_NOSIGNAL);
  std::string out;
  char buf[65536];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 3000) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return out;
}

PanelSettings settings() {
  PanelSettings s;
  s.enabled = true;
  s.host = "127.0.0.1";
  s.port = 0;
  s.static_root = PAPILIO_SOURCE_DIR "/firmware-host/panel/www";
  s.three_root = "/usr/share/javascript/three";
  s.max_clients = 3;
  s.send_queue_bytes = 65536;
  s.send_timeout_s = 1.0;
  return s;
}

PanelModel model() {
  PanelModel m;
  m.joints = {{"left_fore_flap", "gamma", "left", 1.0, -70, 90}};
  m.bus_names = {"servos"};
  m.bus_types = {"sim"};
  // A mesh big enough that asking for it again and again fills any socket's buffers quickly.
  json verts = json::array();
  for (int i = 0; i < 4000; ++i) verts.push_back({i * 1e-3, i * 2e-3});
  m.mesh_json = json{{"fore", {{"vertices", verts}}}}.dump();
  return m;
}

int port_of(const PanelServer& s) {
  const std::string& u = s.url();
  return std::atoi(u.c_str() + u.rfind(':') + 1);
}

papilio::control::TickSample sample(std::int64_t tick) {
  papilio::control::TickSample s;
  s.tick = tick;
  s.t_s = static_cast<double>(tick) * 0.01;
  s.joints = 1;
  s.angles_deg[1] = static_cast<double>(tick % 90);
  return s;
}

TEST(PanelServer, ServesThePageAndThreeJsAndNothingElse) {
  PanelServer server(settings(), model(), PanelControls{});
  const int port = port_of(server);
  const std::string index = http_get(port, "/");
  EXPECT_NE(index.find("200 OK"), std::string::npos);
  EXPECT_NE(index.find("<canvas id=\"view\""), std::string::npos);
  EXPECT_NE(index.find("X-Content-Type-Options: nosniff"), std::string::npos);
  EXPECT_NE(http_get(port, "/three/build/three.min.js").find("200 OK"), std::string::npos);
  for (const char* bad : {"/../../../../etc/passwd", "/three/../../../etc/passwd", "/.git/config", "/nope.html",
                          "/three/%2e%2e/%2e%2e/etc/passwd", "/rpc"})
    EXPECT_NE(http_get(port, bad).find("404"), std::string::npos) << bad;
}

TEST(PanelServer, AnswersOverTheWebSocketAndPushesASubscription) {
  PanelServer server(settings(), model(), PanelControls{});
  RawClient c(port_of(server));
  ASSERT_EQ(c.status(), 101) << c.head();
  for (int i = 0; i < 50; ++i) server.on_sample(sample(i));
  PanelStatus st;
  st.tick = 49;
  st.state = papilio::control::SafetyState::running;
  server.publish_status(st);
  server.on_sample(sample(50));  // telemetry takes the status with a sample
  const json s = c.call("status");
  EXPECT_EQ(s.at("result").at("state"), "running");
  EXPECT_EQ(s.at("result").at("panel").at("clients"), 1);
  c.send("not json");
  EXPECT_EQ(json::parse(*c.frame()).at("error").at("code"), -32700);
  c.send("{}", 2);  // a binary frame
  EXPECT_EQ(json::parse(*c.frame()).at("error").at("code"), -32600);
  const json sub = c.call("subscribe", {{"objects", {"angles"}}, {"rate_hz", 30}}, 2);
  ASSERT_TRUE(sub.contains("result")) << sub.dump();
  for (int i = 51; i < 60; ++i) server.on_sample(sample(i));
  const json u = c.next_update();
  ASSERT_FALSE(u.is_null());
  const json& rows = u.at("params").at("samples");
  ASSERT_GE(rows.size(), 1u);
  EXPECT_GE(rows.front().at("tick").get<int>(), 50);  // from the newest on, not the history
  EXPECT_TRUE(rows.front().contains("angles"));
  EXPECT_FALSE(rows.front().contains("cmd"));
  // `set` reaches the loop's side through the mailbox; the newest wins.
  c.call("set", {{"speed", 0.25}}, 3);
  c.call("set", {{"speed", 0.75}}, 4);
  PanelControls got;
  ASSERT_TRUE(server.take_controls(got));
  EXPECT_EQ(got.show.levels.speed, 0.75);
  EXPECT_FALSE(server.take_controls(got));
}

TEST(PanelServer, AFrameOverTheLimitGetsItsErrorAndTheConnectionCloses) {
  PanelServer server(settings(), model(), PanelControls{});
  RawClient c(port_of(server));
  ASSERT_EQ(c.status(), 101);
  c.send(std::string(70000, ' '));
  const auto f = c.frame();
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(json::parse(*f).at("error").at("code"), -32000);
  EXPECT_TRUE(c.closed_within(3000));
  EXPECT_EQ(server.counters().frames_too_large, 1u);
  RawClient d(port_of(server));  // the server is fine
  EXPECT_TRUE(d.call("status").contains("result"));
}

TEST(PanelServer, ATokenIsAskedForWhenConfiguredAndAnotherSitesPageIsRefused) {
  PanelSettings s = settings();
  s.token = "abcdefghijklmnopqrstuvwx";
  PanelServer server(s, model(), PanelControls{});
  const int port = port_of(server);
  RawClient none(port);
  EXPECT_EQ(none.status(), 401);
  RawClient wrong(port, "?token=abcdefghijklmnopqrstuvwy");
  EXPECT_EQ(wrong.status(), 401);
  RawClient right(port, "?token=abcdefghijklmnopqrstuvwx");
  EXPECT_EQ(right.status(), 101);
  EXPECT_TRUE(right.call("status").contains("result"));
  EXPECT_EQ(server.counters().refused_connections, 2u);

  PanelServer open(settings(), model(), PanelControls{});
  RawClient evil(port_of(open), "", "Origin: http://evil.example\r\n");
  EXPECT_EQ(evil.status(), 403);
  RawClient same(port_of(open), "", fmt::format("Origin: http://127.0.0.1:{}\r\n", port_of(open)));
  EXPECT_EQ(same.status(), 101);
}

TEST(PanelServer, OneClientMoreThanMaxClientsIsRefused) {
  PanelServer server(settings(), model(), PanelControls{});
  const int port = port_of(server);
  RawClient a(port), b(port), c(port);
  ASSERT_EQ(c.status(), 101);
  RawClient d(port);
  EXPECT_EQ(d.status(), 503);
  EXPECT_EQ(server.counters().refused_connections, 1u);
}

TEST(PanelServer, AClientThatNeverReadsIsDroppedAndTheLoopsSideNeverWaits) {
  PanelServer server(settings(), model(), PanelControls{});
  const int port = port_of(server);
  RawClient good(port);
  ASSERT_EQ(good.status(), 101);
  {
    RawClient stuck(port, "", "", 4096);
    ASSERT_EQ(stuck.status(), 101);
    // 300 meshes of 100 kB asked for, none read: more than the kernel's buffers and the queue.
    const std::string ask = json{{"jsonrpc", "2.0"}, {"method", "mesh"}, {"id", 1}}.dump();
    for (int i = 0; i < 300; ++i) stuck.send(ask);
    // Meanwhile the loop's side of the panel and telemetry go on, each call returning: the
    // mailboxes are wait-free and on_sample's lock is never held across a socket write.
    PanelControls got;
    long ticks = 0, taken = 0;
    std::uint32_t estop_serial = 0;
    for (std::int64_t t = 0; t < 20000; ++t) {
      PanelStatus st;
      st.tick = t;
      server.publish_status(st);
      if (server.take_controls(got)) {
        ++taken;
        estop_serial = got.show.estop_serial;
      }
      server.on_sample(sample(t));
      ++ticks;
      if (t == 10000) good.send(json{{"jsonrpc", "2.0"}, {"method", "estop"}, {"id", 7}}.dump());
    }
    EXPECT_EQ(ticks, 20000);
    EXPECT_LE(taken, 1);
    EXPECT_EQ(server.counters().samples, 20000u);
    // The good client was served all along.
    const json r = good.next_reply(7);
    ASSERT_FALSE(r.is_null());
    EXPECT_EQ(r.at("result").at("estop"), "latched at the next tick");
    for (int i = 0; i < 100 && server.counters().dropped_clients == 0; ++i) std::this_thread::sleep_for(50ms);
    EXPECT_EQ(server.counters().dropped_clients, 1u);
    stuck.send(ask);  // its next frame closes it, if nothing did before
    EXPECT_TRUE(stuck.closed_within(5000));
    // The e-stop reached the loop's side: in the loop above, or now.
    if (server.take_controls(got)) estop_serial = got.show.estop_serial;
    EXPECT_EQ(estop_serial, 1u);
  }
  EXPECT_TRUE(good.call("status", nullptr, 8).contains("result"));
}

TEST(PanelServer, APortThatIsTakenIsAClearError) {
  PanelServer first(settings(), model(), PanelControls{});
  PanelSettings s = settings();
  s.port = static_cast<std::uint16_t>(port_of(first));
  try {
    PanelServer second(s, model(), PanelControls{});
    FAIL() << "bound twice";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("Fix: another port"), std::string::npos) << e.what();
  }
}

}  // namespace
