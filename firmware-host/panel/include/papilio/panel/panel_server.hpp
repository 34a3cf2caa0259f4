#pragma once
// The live panel's web server (docs/panel.md), on civetweb (Debian libcivetweb-dev): the page's
// static files, three.js from Debian's libjs-three, and the JSON-RPC API (rpc.hpp) on one
// WebSocket, /rpc. The tick never waits on it: samples come from the telemetry thread (which the
// loop feeds through its bounded queue), the loop's status and the panel's controls cross in
// latest-value mailboxes, and every client has a writer thread of its own with a bounded queue,
// so a client that does not read is dropped without holding up anyone else.
#include <pthread.h>

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "papilio/hal/latest_mailbox.hpp"
#include "papilio/panel/panel_settings.hpp"
#include "papilio/panel/rpc.hpp"

struct mg_context;
struct mg_connection;

namespace papilio::panel {

class PanelServer {
 public:
  /// Binds and starts serving. Throws std::runtime_error naming what failed and a fix (the port
  /// taken, the page's files not found). `initial`: the controls the run starts with.
  PanelServer(const PanelSettings& settings, PanelModel model, const PanelControls& initial);
  ~PanelServer();
  PanelServer(const PanelServer&) = delete;
  PanelServer& operator=(const PanelServer&) = delete;

  /// Stops serving: closes every client and joins its thread (the destructor does too).
  void stop();

  /// Telemetry thread: one tick's sample, as the queue delivered it. Takes the newest status too.
  void on_sample(const control::TickSample& sample);
  /// Loop thread (PanelLink): the loop's state now. Wait-free.
  void publish_status(const PanelStatus& status) { status_box_.publish(status); }
  /// Loop thread (PanelLink): the controls the clients asked for, when they changed. Wait-free.
  bool take_controls(PanelControls& out) { return controls_box_.take(out); }

  /// The address clients reach, e.g. "http://127.0.0.1:8080/".
  const std::string& url() const { return url_; }
  /// The server's counters now (any thread).
  PanelCounters counters() const;
  /// Where the page's files were found.
  const std::string& static_root() const { return static_root_; }

  // civetweb's callbacks (on its worker threads), public for the C trampolines only.
  int on_connect(const mg_connection* conn);
  void on_ready(mg_connection* conn);
  int on_data(mg_connection* conn, int bits, char* data, std::size_t len);
  void on_close(const mg_connection* conn);
  int on_http(mg_connection* conn);

 private:
  struct Client {
    mg_connection* conn = nullptr;
    Session session;  // guarded by the server's mutex_
    std::mutex m;     // guards what follows
    std::condition_variable wake;
    std::deque<std::string> outbox;
    std::size_t queued = 0;
    bool closing = false;  // the connection is going: the writer ends
    bool dropped = false;  // it did not read: nothing more is sent, its next frame closes it
    // The writer: a pthread with a small stack, since under mlockall (papilio run's real time) a
    // thread's whole stack is resident, and std::thread's 8 MB would be that much RSS per client.
    pthread_t writer{};
    bool writing = false;
  };
  void writer_main(Client& c);
  /// Queues `text` for `c`; drops the client (false) when its queue is full.
  bool enqueue(Client& c, std::string text);
  /// Marks `c` dropped (once; its mutex held): nothing more is sent to it.
  void drop(Client& c);
  Client* find(const mg_connection* conn);

  PanelSettings settings_;
  PanelModel model_;
  std::string static_root_, url_;
  std::int64_t started_ns_ = 0;
  mg_context* ctx_ = nullptr;

  mutable std::mutex mutex_;  // guards the state below and every Session
  std::vector<std::unique_ptr<Client>> clients_;
  // Connections accepted but not yet ready, counted against max_clients (at most that many).
  std::vector<const mg_connection*> pending_;
  PanelCounters counters_;
  std::atomic<std::uint64_t> dropped_clients_{0};  // counted where a client's own lock is held
  PanelStatus status_{};
  PanelControls controls_{};
  // The newest samples, a ring: writers copy out those newer than their last push.
  std::vector<control::TickSample> ring_;  ///< their `flock` pointers cleared: it is telemetry's
  /// A flock's positions at the newest sample (one per PanelModel butterfly; empty: one butterfly).
  std::vector<std::array<double, 3>> flock_;
  std::size_t ring_next_ = 0, ring_count_ = 0;

  hal::LatestMailbox<PanelStatus> status_box_;      // loop → telemetry thread
  hal::LatestMailbox<PanelControls> controls_box_;  // clients (one at a time, under mutex_) → loop
  PanelStatus taken_status_{};                      // the telemetry thread's own
};

}  // namespace papilio::panel
