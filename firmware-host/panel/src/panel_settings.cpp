#include "papilio/panel/panel_settings.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace papilio::panel {

namespace {

constexpr std::size_t kMinToken = 16, kMaxToken = 256;

std::string errno_text() { return std::strerror(errno); }

}  // namespace

std::string read_token_file(const std::string& path, unsigned uid) {
  // O_NOFOLLOW: the file itself, not whatever a link points to; its mode is what is checked.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0)
    throw std::runtime_error("cannot open \"" + path + "\" (" + errno_text() +
                             "). Fix: write a token of 16 or more characters into it, e.g. `head -c 24 /dev/urandom "
                             "| base64 > " +
                             path + " && chmod 600 " + path + "`, as the user papilio runs as");
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw std::runtime_error("\"" + path + "\" is not a regular file. Fix: name a file that holds the token");
  }
  if (st.st_uid != uid || (st.st_mode & 077) != 0) {
    ::close(fd);
    char mode[8];
    std::snprintf(mode, sizeof mode, "%03o", static_cast<unsigned>(st.st_mode & 0777));
    throw std::runtime_error("\"" + path + "\" (mode " + mode + ", owner uid " + std::to_string(st.st_uid) +
                             ") can be read by others than the user papilio runs as (uid " + std::to_string(uid) +
                             "). Fix: `chown` it to that user and `chmod 600 " + path + "`");
  }
  char buf[kMaxToken + 2];
  const ssize_t n = ::read(fd, buf, sizeof buf);
  ::close(fd);
  if (n < 0) throw std::runtime_error("cannot read \"" + path + "\" (" + errno_text() + "). Fix: check the file");
  std::string token(buf, static_cast<std::size_t>(n));
  while (!token.empty() && (token.back() == '\n' || token.back() == '\r')) token.pop_back();
  if (token.size() < kMinToken || token.size() > kMaxToken)
    throw std::runtime_error("the token in \"" + path + "\" has " + std::to_string(token.size()) +
                             " characters; it needs 16 to 256. Fix: `head -c 24 /dev/urandom | base64 > " + path + "`");
  for (const char c : token)
    // Printable ASCII, no space: it travels in a URL's query (?token=...) as it is.
    if (c <= ' ' || c > '~' || c == '&' || c == '#' || c == '%' || c == '+')
      throw std::runtime_error("the token in \"" + path +
                               "\" holds a space, a control character or one of & # % +, which a URL would change. "
                               "Fix: letters, digits and / = - _ . only, e.g. `head -c 24 /dev/urandom | base64 > " +
                               path + "`");
  return token;
}

void read_panel(configfile::ConfigSection& c, PanelSettings& s) {
  s.line = c.line();
  const std::string listen = c.get_string("listen", "");
  if (listen.empty())
    c.fail("listen", "is missing: the panel listens only where told. Fix: listen = \"127.0.0.1:8080\" (this board "
                     "only), or the address of a network interface with a token_file");
  const auto colon = listen.rfind(':');
  in_addr a{};
  if (colon == std::string::npos || inet_pton(AF_INET, listen.substr(0, colon).c_str(), &a) != 1)
    c.fail("listen", "\"" + listen + "\" is no IPv4 address and port. Fix: e.g. listen = \"127.0.0.1:8080\"");
  const std::string port_text = listen.substr(colon + 1);
  long port = 0;
  if (port_text.empty() || port_text.size() > 5 || port_text.find_first_not_of("0123456789") != std::string::npos ||
      (port = std::stol(port_text)) < 0 || port > 65535)
    // Port 0: any free one, which the run's banner names (the tests use it).
    c.fail("listen", "\"" + listen + "\" has no port from 0 to 65535. Fix: e.g. listen = \"127.0.0.1:8080\"");
  s.enabled = true;
  s.host = listen.substr(0, colon);
  s.port = static_cast<std::uint16_t>(port);
  s.loopback = (ntohl(a.s_addr) >> 24) == 127;
  s.token_file = c.get_string("token_file", "");
  if (!s.token_file.empty()) {
    try {
      s.token = read_token_file(s.token_file, static_cast<unsigned>(::geteuid()));
    } catch (const std::exception& e) {
      c.fail("token_file", e.what());
    }
  } else if (!s.loopback) {
    c.fail("token_file", "is missing: the panel listens on " + s.host +
                             ", which other machines can reach, and would let anyone there steer the sculpture. Fix: "
                             "token_file = \"/etc/papilio/panel.token\", a file only the user papilio runs as can "
                             "read (chmod 600), or listen on 127.0.0.1");
  }
  s.static_root = c.get_string("static_root", "");
  s.three_root = c.get_string("three_root", "/usr/share/javascript/three");
  s.max_clients = static_cast<int>(c.get_int("max_clients", s.max_clients, 1, 32));
  s.max_rate_hz = c.get_double("max_rate_hz", s.max_rate_hz, 1.0, 30.0, "Hz");
  s.max_frame_bytes = static_cast<int>(c.get_int("max_frame_bytes", s.max_frame_bytes, 1024, 1 << 20));
  s.send_queue_bytes = static_cast<int>(c.get_int("send_queue_bytes", s.send_queue_bytes, 65536, 64 << 20));
  s.send_timeout_s = c.get_double("send_timeout_s", s.send_timeout_s, 0.1, 30.0, "s");
  c.finish();
}

std::string describe(const PanelSettings& s) {
  if (!s.enabled) return "off (no [panel] listen): nothing listens";
  return "http://" + s.host + ":" +
         (s.port == 0 ? std::string("<any free port, named when it starts>") : std::to_string(s.port)) + "/" +
         (s.token.empty() ? std::string(", no token (this board only)")
                          : ", token from " + s.token_file + (s.loopback ? "" : " (reachable from the network)"));
}

}  // namespace papilio::panel
