#pragma once
// The [panel] section of a sculpture config (docs/panel.md, "Turning it on"): the live panel's
// web server. Off unless the section names `listen`; bound to loopback unless it names another
// address, and then only with a token from a file that the user papilio runs as alone can read.
#include <cstdint>
#include <string>

#include "papilio/configfile/section.hpp"

namespace papilio::panel {

struct PanelSettings {
  bool enabled = false;     ///< [panel] listen is there
  std::string host;         ///< the IPv4 address to bind, dotted
  std::uint16_t port = 0;   ///< the TCP port
  bool loopback = true;     ///< host is in 127.0.0.0/8: reachable from this board only
  std::string token_file;   ///< where the token was read (empty: none)
  std::string token;        ///< a client must give it (?token=...); empty: none asked
  std::string static_root;  ///< the page's files; empty: found beside the program or installed
  std::string three_root = "/usr/share/javascript/three";  ///< three.js (Debian libjs-three)
  int max_clients = 4;                                     ///< WebSocket clients at once; one more is refused
  double max_rate_hz = 30.0;                               ///< the fastest a subscription is pushed
  int max_frame_bytes = 65536;                             ///< a bigger request frame closes the connection
  int send_queue_bytes = 1 << 20;  ///< a client with this much unsent is dropped: it does not read
  double send_timeout_s = 2.0;     ///< a write that waits this long on a client drops it
  int line = 0;                    ///< where the section starts, for messages
};

/// Reads [panel] into `s` and, with a token_file, the token from it (checked: a regular file of
/// the user papilio runs as, with no access for group or others, 16 to 256 printable characters).
/// Throws configfile::ConfigError naming the file, line, key and a fix.
void read_panel(configfile::ConfigSection& section, PanelSettings& s);

/// What `papilio check` says of the panel: where it listens and whether it asks for a token, or
/// that it is off.
std::string describe(const PanelSettings& s);

/// Checks the token file at `path` and returns its token, or throws std::runtime_error with the
/// reason and a fix. `uid`: the user papilio runs as.
std::string read_token_file(const std::string& path, unsigned uid);

}  // namespace papilio::panel
