#include "papilio/panel/panel_server.hpp"

#include <arpa/inet.h>
#include <civetweb.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "papilio/hal/clock.hpp"

namespace papilio::panel {

namespace {

namespace fs = std::filesystem;

// Samples the ring keeps: a second and more at 100 Hz, enough for a push at 1 Hz to carry its
// spread of kMaxSamplesPerPush.
constexpr std::size_t kRingSamples = 256;

PanelServer* self(const mg_connection* conn) {
  return static_cast<PanelServer*>(mg_get_user_data(mg_get_context(conn)));
}

int connect_cb(const mg_connection* conn, void*) { return self(conn)->on_connect(conn); }
void ready_cb(mg_connection* conn, void*) { self(conn)->on_ready(conn); }
int data_cb(mg_connection* conn, int bits, char* data, std::size_t len, void*) {
  return self(conn)->on_data(conn, bits, data, len);
}
void close_cb(const mg_connection* conn, void*) { self(conn)->on_close(conn); }
int http_cb(mg_connection* conn, void*) { return self(conn)->on_http(conn); }
int log_cb(const mg_connection*, const char* message) {
  spdlog::debug("panel: civetweb: {}", message);
  return 1;  // handled: civetweb writes nothing of its own to stderr
}

// A URL path of the page's files: letters, digits and . _ - / only, no "..", nothing hidden.
bool safe_path(std::string_view p) {
  if (p.empty() || p.size() > 200 || p.find("..") != std::string_view::npos || p.find("//") != std::string_view::npos ||
      p.find("/.") != std::string_view::npos || p.front() == '.')
    return false;
  return std::all_of(p.begin(), p.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
           c == '-' || c == '/';
  });
}

// Compares in time that does not depend on where the first difference is.
bool same_token(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned char>(a[i] ^ b[i % std::max<std::size_t>(1, b.size())]);
  return diff == 0;
}

// The page's files: [panel] static_root, else beside the program in a checkout, else installed.
std::string find_static_root(const std::string& configured) {
  if (!configured.empty()) {
    if (!fs::exists(fs::path(configured) / "index.html"))
      throw std::runtime_error("[panel] static_root \"" + configured +
                               "\" has no index.html. Fix: name the folder of the panel's page "
                               "(firmware-host/panel/www in a checkout, /usr/share/papilio/panel installed), or leave "
                               "static_root out");
    return configured;
  }
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  std::vector<fs::path> candidates;
  if (!ec) {
    candidates.push_back(exe.parent_path() / "../../firmware-host/panel/www");
    candidates.push_back(exe.parent_path() / "../share/papilio/panel");
  }
  candidates.emplace_back("/usr/share/papilio/panel");
  for (const fs::path& c : candidates)
    if (fs::exists(c / "index.html", ec)) return fs::weakly_canonical(c, ec).string();
  throw std::runtime_error("[panel]: the panel's page is not found (looked beside the program and in "
                           "/usr/share/papilio/panel). Fix: set [panel] static_root to the folder holding its "
                           "index.html (firmware-host/panel/www in a checkout)");
}

void write_refusal(const mg_connection* conn, int code, const char* reason, const std::string& body) {
  auto* c = const_cast<mg_connection*>(conn);  // civetweb hands the connect handler a const one
  mg_printf(c, "HTTP/1.1 %d %s\r\nContent-Type: text/plain\r\nContent-Length: %zu\r\nConnection: close\r\n\r\n%s", code,
            reason, body.size(), body.c_str());
}

}  // namespace

PanelServer::PanelServer(const PanelSettings& settings, PanelModel model, const PanelControls& initial)
    : settings_(settings),
      model_(std::move(model)),
      controls_(initial),
      ring_(kRingSamples),
      flock_(model_.butterflies.size(), std::array<double, 3>{0.0, 0.0, 0.0}) {
  static_root_ = find_static_root(settings_.static_root);
  if (!fs::exists(fs::path(settings_.three_root) / "build/three.min.js"))
    throw std::runtime_error("[panel] three_root \"" + settings_.three_root +
                             "\" has no build/three.min.js. Fix: `apt-get install libjs-three` (Debian's three.js), "
                             "or set three_root to where it is");
  started_ns_ = hal::monotonic_ns();
  mg_init_library(0);
  const std::string listen = settings_.host + ":" + std::to_string(settings_.port);
  // A worker per client and four for the page's files; each write waits at most send_timeout_s.
  const std::string threads = std::to_string(settings_.max_clients + 4);
  const std::string timeout = std::to_string(static_cast<long>(settings_.send_timeout_s * 1000.0));
  const char* options[] = {
      "listening_ports", listen.c_str(), "num_threads", threads.c_str(), "request_timeout_ms", timeout.c_str(),
      // An idle client is pinged every 10 s; one that cannot take the ping goes.
      "websocket_timeout_ms", "10000", "enable_websocket_ping_pong", "yes", "enable_keep_alive", "no",
      "keep_alive_timeout_ms", "500", "document_root", static_root_.c_str(), "enable_directory_listing", "no", nullptr};
  mg_callbacks callbacks{};
  callbacks.log_message = log_cb;
  unsigned code = 0;
  char text[256] = "";
  mg_error_data error{&code, text, sizeof text};
  mg_init_data init{&callbacks, this, options};
  ctx_ = mg_start2(&init, &error);
  if (!ctx_) {
    mg_exit_library();
    throw std::runtime_error("[panel] listen = \"" + listen + "\": cannot serve there (" + text +
                             "). Fix: another port, or stop what holds this one (`ss -ltnp | grep :" +
                             std::to_string(settings_.port) + "`)");
  }
  mg_server_port ports[4]{};
  const int n = mg_get_server_ports(ctx_, 4, ports);
  const int port = n > 0 ? ports[0].port : settings_.port;
  url_ = "http://" + settings_.host + ":" + std::to_string(port) + "/";
  mg_set_request_handler(ctx_, "/", http_cb, nullptr);
  mg_set_websocket_handler(ctx_, "/rpc", connect_cb, ready_cb, data_cb, close_cb, nullptr);
}

PanelServer::~PanelServer() { stop(); }

void PanelServer::stop() {
  if (!ctx_) return;
  {
    std::lock_guard lock(mutex_);
    for (auto& c : clients_) {
      std::lock_guard cl(c->m);
      c->closing = true;
      c->wake.notify_all();
    }
  }
  // mg_stop closes every connection; each close handler joins its writer. civetweb's listening
  // thread sees the stop only when its poll of the socket returns, up to 2 s later: a connection
  // of our own wakes it, so a run ends when it should.
  std::atomic<bool> stopped{false};
  std::thread stopper([&] {
    mg_stop(ctx_);
    stopped = true;
  });
  const std::string u = url_.substr(7, url_.size() - 8);  // host:port
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(std::atoi(u.c_str() + u.rfind(':') + 1)));
  inet_pton(AF_INET, settings_.host == "0.0.0.0" ? "127.0.0.1" : settings_.host.c_str(), &a.sin_addr);
  for (int i = 0; i < 200 && !stopped; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd >= 0) {
      (void)::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
      ::close(fd);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  stopper.join();
  ctx_ = nullptr;
  mg_exit_library();
}

PanelCounters PanelServer::counters() const {
  std::lock_guard lock(mutex_);
  PanelCounters k = counters_;
  k.dropped_clients = dropped_clients_.load();
  return k;
}

void PanelServer::on_sample(const control::TickSample& sample) {
  const bool fresh = status_box_.take(taken_status_);
  std::lock_guard lock(mutex_);
  ring_[ring_next_] = sample;
  ring_[ring_next_].flock = nullptr;  // telemetry's, valid only during this call
  // The flock where it is now (the page draws it at the newest sample); sized once, no allocation.
  if (sample.flock)
    for (std::size_t b = 0; b < flock_.size() && b < static_cast<std::size_t>(sample.butterflies); ++b)
      flock_[b] = {sample.flock[b].position.x(), sample.flock[b].position.y(), sample.flock[b].position.z()};
  ring_next_ = (ring_next_ + 1) % ring_.size();
  ring_count_ = std::min(ring_count_ + 1, ring_.size());
  ++counters_.samples;
  if (fresh) status_ = taken_status_;
}

PanelServer::Client* PanelServer::find(const mg_connection* conn) {
  for (auto& c : clients_)
    if (c->conn == conn) return c.get();
  return nullptr;
}

int PanelServer::on_connect(const mg_connection* conn) {
  const mg_request_info* ri = mg_get_request_info(conn);
  // Decided under the lock, answered after it: no socket write is made under mutex_, which
  // telemetry's on_sample takes.
  int code = 0;
  {
    std::lock_guard lock(mutex_);
    ++counters_.connections;
    if (!settings_.token.empty()) {
      // A token, when the panel has one: ?token=... on the WebSocket's URL (a browser's WebSocket
      // cannot send headers of its own).
      char given[300] = "";
      const char* q = ri->query_string ? ri->query_string : "";
      const int got = mg_get_var(q, std::strlen(q), "token", given, sizeof given);
      if (got <= 0 || !same_token(given, settings_.token)) code = 401;
    } else {
      // Without a token (loopback only), a page from another site in this board's browser must
      // not steer the sculpture: a browser names the page's origin, and it must be this server's.
      const char* origin = mg_get_header(conn, "Origin");
      const char* host = mg_get_header(conn, "Host");
      if (origin && (!host || std::string(origin) != std::string("http://") + host)) code = 403;
    }
    if (code == 0 && clients_.size() + pending_.size() >= static_cast<std::size_t>(settings_.max_clients)) code = 503;
    if (code == 0) {
      pending_.push_back(conn);
      return 0;
    }
    ++counters_.refused_connections;
  }
  if (code == 401)
    write_refusal(conn, 401, "Unauthorized",
                  "papilio panel: this panel needs its token: open the page as http://<host>:<port>/?token=...\n");
  else if (code == 403)
    write_refusal(conn, 403, "Forbidden", "papilio panel: another site's page may not use this panel\n");
  else
    write_refusal(conn, 503, "Service Unavailable",
                  "papilio panel: " + std::to_string(settings_.max_clients) +
                      " clients already ([panel] max_clients)\n");
  return 1;
}

void PanelServer::on_ready(mg_connection* conn) {
  auto c = std::make_unique<Client>();
  c->conn = conn;
  Client& ref = *c;
  {
    std::lock_guard lock(mutex_);
    pending_.erase(std::remove(pending_.begin(), pending_.end(), conn), pending_.end());
    clients_.push_back(std::move(c));
    counters_.clients = static_cast<int>(clients_.size());
  }
  // 256 KiB: a reply's JSON is formatted on it; nothing recurses deeply (rpc.cpp bounds nesting).
  struct Start {
    PanelServer* server;
    Client* client;
  };
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstacksize(&attr, 256 * 1024);
  auto* start = new Start{this, &ref};
  const auto main = [](void* arg) -> void* {
    std::unique_ptr<Start> s(static_cast<Start*>(arg));
    s->server->writer_main(*s->client);
    return nullptr;
  };
  if (pthread_create(&ref.writer, &attr, main, start) == 0) {
    ref.writing = true;
  } else {
    delete start;
    std::lock_guard lock(ref.m);
    drop(ref);  // no thread to write for it: its next frame closes it
  }
  pthread_attr_destroy(&attr);
}

bool PanelServer::enqueue(Client& c, std::string text) {
  std::lock_guard lock(c.m);
  if (c.dropped || c.closing) return false;
  if (c.queued + text.size() > static_cast<std::size_t>(settings_.send_queue_bytes)) {
    drop(c);
    c.outbox.clear();
    c.wake.notify_all();
    return false;
  }
  c.queued += text.size();
  c.outbox.push_back(std::move(text));
  c.wake.notify_all();
  return true;
}

int PanelServer::on_data(mg_connection* conn, int bits, char* data, std::size_t len) {
  const int opcode = bits & 0x0f;
  if (opcode == MG_WEBSOCKET_OPCODE_CONNECTION_CLOSE) return 0;
  if (opcode == MG_WEBSOCKET_OPCODE_PING || opcode == MG_WEBSOCKET_OPCODE_PONG) return 1;
  Client* c = nullptr;
  Reply reply;
  bool publish = false;
  PanelControls published;
  {
    std::lock_guard lock(mutex_);
    c = find(conn);
    if (!c) return 0;
    {
      std::lock_guard cl(c->m);
      if (c->dropped) return 0;  // it did not read what it was sent: closed at its next frame
    }
    if (opcode != MG_WEBSOCKET_OPCODE_TEXT || (bits & 0x80) == 0) {
      // Binary frames and fragments are no JSON-RPC the panel speaks.
      reply = {
          R"({"jsonrpc":"2.0","error":{"code":-32600,"message":"invalid request","data":"one text frame a request"},"id":null})",
          false};
    } else {
      counters_.dropped_clients = dropped_clients_.load();
      RpcContext ctx{model_, status_, counters_, controls_};
      ctx.max_rate_hz = settings_.max_rate_hz;
      ctx.max_frame_bytes = settings_.max_frame_bytes;
      ctx.now_ns = hal::monotonic_ns();
      ctx.started_ns = started_ns_;
      if (ring_count_ > 0) ctx.newest_tick = ring_[(ring_next_ + ring_.size() - 1) % ring_.size()].tick;
      reply = handle_frame(std::string_view(data, len), c->session, ctx);
      if (len > static_cast<std::size_t>(settings_.max_frame_bytes)) ++counters_.frames_too_large;
      if (ctx.controls_changed) {
        publish = true;
        published = controls_;
      }
    }
    // Published under the lock: the mailbox has one producer at a time.
    if (publish) controls_box_.publish(published);
  }
  if (!reply.text.empty() && !enqueue(*c, std::move(reply.text))) return 0;
  return reply.close ? 0 : 1;
}

void PanelServer::on_close(const mg_connection* conn) {
  std::unique_ptr<Client> gone;
  {
    std::lock_guard lock(mutex_);
    auto it = std::find_if(clients_.begin(), clients_.end(), [&](const auto& c) { return c->conn == conn; });
    if (it == clients_.end()) {
      // Refused before it was ready, or its handshake failed: its place is free again.
      pending_.erase(std::remove(pending_.begin(), pending_.end(), conn), pending_.end());
      return;
    }
    gone = std::move(*it);
    clients_.erase(it);
    counters_.clients = static_cast<int>(clients_.size());
  }
  {
    std::lock_guard cl(gone->m);
    gone->closing = true;
    gone->wake.notify_all();
  }
  if (gone->writing) pthread_join(gone->writer, nullptr);
}

void PanelServer::writer_main(Client& c) {
  std::vector<control::TickSample> batch;
  batch.reserve(kRingSamples);
  std::vector<std::array<double, 3>> flock;
  std::int64_t wait_ns = 50'000'000;
  for (;;) {
    std::string text;
    {
      std::unique_lock lock(c.m);
      c.wake.wait_for(lock, std::chrono::nanoseconds(wait_ns),
                      [&] { return c.closing || c.dropped || !c.outbox.empty(); });
      if (c.dropped) break;
      // Closing: the replies already queued still go (the error that closed it, say), then it ends.
      if (c.closing && c.outbox.empty()) break;
      if (!c.outbox.empty()) {
        text = std::move(c.outbox.front());
        c.outbox.pop_front();
      }
    }
    if (!text.empty()) {
      const std::size_t n = text.size();
      // Waits at most send_timeout_s (civetweb's request_timeout_ms) on a client that does not read.
      const int sent = mg_websocket_write(c.conn, MG_WEBSOCKET_OPCODE_TEXT, text.data(), n);
      std::lock_guard lock(c.m);
      c.queued -= std::min(c.queued, n);
      if (sent <= 0) {
        drop(c);
        break;
      }
      if (!c.outbox.empty() || c.closing) {
        wait_ns = 0;
        continue;
      }
    }
    // A push, when the subscription's time has come.
    const std::int64_t now = hal::monotonic_ns();
    Subscription sub;
    PanelStatus status;
    PanelCounters counters;
    batch.clear();
    {
      std::lock_guard lock(mutex_);
      Subscription& s = c.session.sub;
      if (!s.active) {
        wait_ns = 50'000'000;
        continue;
      }
      if (now < s.next_ns) {
        wait_ns = std::clamp<std::int64_t>(s.next_ns - now, 1'000'000, 50'000'000);
        continue;
      }
      for (std::size_t k = 0; k < ring_count_; ++k) {
        const auto& x = ring_[(ring_next_ + ring_.size() - ring_count_ + k) % ring_.size()];
        if (x.tick > s.last_tick) batch.push_back(x);
      }
      const auto period = static_cast<std::int64_t>(1e9 / s.rate_hz);
      s.next_ns = std::max(s.next_ns + period, now + period / 2);
      if (!batch.empty()) s.last_tick = batch.back().tick;
      sub = s;
      status = status_;
      flock = flock_;
      counters = counters_;
      counters.dropped_clients = dropped_clients_.load();
      wait_ns = std::clamp<std::int64_t>(s.next_ns - now, 1'000'000, 50'000'000);
    }
    std::string update = format_update(sub, batch, status, model_, counters, now, started_ns_, flock);
    if (update.empty()) continue;
    {
      std::lock_guard lock(c.m);
      if (c.queued + update.size() > static_cast<std::size_t>(settings_.send_queue_bytes)) {
        drop(c);
        break;
      }
    }
    if (mg_websocket_write(c.conn, MG_WEBSOCKET_OPCODE_TEXT, update.data(), update.size()) <= 0) {
      std::lock_guard lock(c.m);
      drop(c);
      break;
    }
  }
}

void PanelServer::drop(Client& c) {
  if (c.dropped) return;
  c.dropped = true;
  c.wake.notify_all();
  dropped_clients_.fetch_add(1);
  spdlog::warn("panel: a client was dropped: it did not read what it was sent ([panel] send_queue_bytes = {}, "
               "send_timeout_s = {:g} s)",
               settings_.send_queue_bytes, settings_.send_timeout_s);
}

int PanelServer::on_http(mg_connection* conn) {
  const mg_request_info* ri = mg_get_request_info(conn);
  const std::string method = ri->request_method ? ri->request_method : "";
  if (method != "GET" && method != "HEAD") {
    mg_send_http_error(conn, 405, "%s", "papilio panel: GET only");
    return 405;
  }
  std::string uri = ri->local_uri ? ri->local_uri : "/";
  if (uri == "/") uri = "/index.html";
  std::string path;
  if (uri.rfind("/three/", 0) == 0 && safe_path(uri.substr(7))) path = settings_.three_root + "/" + uri.substr(7);
  else if (uri != "/rpc" && safe_path(uri.substr(1))) path = static_root_ + uri;
  std::error_code ec;
  if (path.empty() || !fs::is_regular_file(path, ec)) {
    mg_send_http_error(conn, 404, "%s",
                       uri == "/rpc" ? "papilio panel: /rpc is the JSON-RPC WebSocket" : "papilio panel: not found");
    return 404;
  }
  mg_send_mime_file2(conn, path.c_str(), nullptr,
                     "X-Content-Type-Options: nosniff\r\nCache-Control: no-cache\r\nX-Frame-Options: DENY\r\n");
  return 200;
}

}  // namespace papilio::panel
