// `papilio bench interactive` driven as a technician would: keys into a terminal, the screen read
// back (tmux: send-keys and capture-pane give the rendered screen), the calibration file out; and
// through a bare pseudo-terminal, that Ctrl-C and the e-stop leave the terminal as it was.
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <sys/ioctl.h>
#include <termios.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "../integration/modbus/modbus_support.hpp"
#include "../support/paths.hpp"
#include "../support/process.hpp"
#include "../support/regex.hpp"
#include "../unit/bench/bench_support.hpp"
#include "papilio/app/bench/files.hpp"
#include "papilio/app/config/settings.hpp"

namespace {

namespace fs = std::filesystem;
using papilio::testing::read_file;
using papilio::testing::run_process;
using papilio::testing::modbus::eventually;
using namespace std::chrono_literals;

using papilio::testing::kBin;
const std::string kTmux = "/usr/bin/tmux";

// Joints by index: 1 is left_fore_flap, 9 the abdomen.
struct Sculpture : papilio::testing::SimSculpture {
  papilio::control::Calibration calibration_of(std::size_t j) const { return settings().calibration.at(j); }
  std::optional<double> pulse(std::size_t j) const { return SimSculpture::pulse(settings().joints.at(j).name); }
};

// A tmux server of our own (its own socket), one window running `command`, 120x34 unless told.
class Tmux {
 public:
  Tmux(const fs::path& dir, const std::string& command, int columns = 120, int rows = 34)
      : dir_(dir), socket_("papilio-bench-test-" + std::to_string(getpid()) + "-" + std::to_string(++count_)) {
    ok_ = fs::exists(kTmux);
    if (!ok_) return;
    tmux({"new-session", "-d", "-x", std::to_string(columns), "-y", std::to_string(rows), "-s", "bench", command});
  }
  ~Tmux() {
    if (ok_) tmux({"kill-server"});
  }
  bool available() const { return ok_; }
  /// The screen as text, one line per row.
  std::string screen() { return tmux({"capture-pane", "-p", "-t", "bench"}); }
  /// Keys by tmux's names ("Down", "Right", "PPage", "c").
  void keys(const std::vector<std::string>& names) {
    std::vector<std::string> args{"send-keys", "-t", "bench"};
    args.insert(args.end(), names.begin(), names.end());
    tmux(args);
  }
  /// Waits until the screen shows `text`; returns the screen then (for messages).
  bool shows(const std::string& text, std::string& last, std::chrono::milliseconds limit = 10s) {
    return eventually([&] { return (last = screen()).find(text) != std::string::npos; }, limit);
  }
  bool shows_re(const std::string& re, std::string& last, std::chrono::milliseconds limit = 10s) {
    const std::regex r(re);
    return eventually([&] { return std::regex_search(last = screen(), r); }, limit);
  }
  /// The process running in the window (the pane's shell's child).
  pid_t program_pid() {
    const std::string shell = tmux({"display-message", "-p", "-t", "bench", "#{pane_pid}"});
    const std::string kids = read_file("/proc/" + std::to_string(std::stoi(shell)) + "/task/" +
                                       std::to_string(std::stoi(shell)) + "/children");
    return kids.empty() ? -1 : std::stoi(kids);
  }

 private:
  std::string tmux(std::vector<std::string> args) {
    args.insert(args.begin(), {kTmux, "-L", socket_, "-f", "/dev/null"});
    return run_process(args, dir_).out;
  }
  fs::path dir_;
  std::string socket_;
  bool ok_ = false;
  static inline int count_ = 0;
};

// The shell command for the window: the tool, then its exit code and the terminal's modes, and a
// pause so the screen can still be read.
std::string window_command(const Sculpture& s) {
  return "TERM=screen " + papilio::testing::emulator_prefix() + kBin + " bench --config " + s.config() +
         " interactive; code=$?; modes=$(stty -a | tr ' ' '\\n' | grep -E '^-?(icanon|echo)$' | tr '\\n' ' '); "
         "echo \"exit=$code modes: ${modes}end\"; sleep 60";
}

TEST(BenchInteractive, KeysJogMarkAndSaveAndTheTerminalIsRestoredOnQuit) {
  Sculpture s;
  Tmux t(s.dir.path(), window_command(s));
  ASSERT_TRUE(t.available()) << "tmux is missing: scripts/install-deps.sh installs it";
  std::string screen;
  ASSERT_TRUE(t.shows("left_fore_flap", screen)) << screen;
  EXPECT_NE(screen.find("papilio bench interactive"), std::string::npos) << screen;
  EXPECT_NE(screen.find("power off"), std::string::npos) << screen;
  // Select the second joint; three fine steps (5 µs) and one coarse (50 µs) up from 1500 µs.
  t.keys({"Down"});
  ASSERT_TRUE(t.shows_re(R"(> left_fore_flap)", screen)) << screen;
  t.keys({"Right", "Right", "Right", "PPage"});
  // Its row: pulse 1565.0 and the feedback of the simulated servo following it.
  ASSERT_TRUE(t.shows_re(R"(> left_fore_flap +1 +722\.0 +1505\.0 +2500\.0 +no +-70\.\.90 +1565\.0 +156[0-9]\.[0-9])",
                         screen, 20s))
      << screen;
  EXPECT_NE(screen.find("power ON"), std::string::npos) << "held while the bench holds it\n" << screen;
  ASSERT_TRUE(t.shows("state: holding", screen)) << screen;
  // Mark the centre there: shown at once, saved only with s.
  t.keys({"c"});
  ASSERT_TRUE(t.shows("center marked at 1565.0", screen)) << screen;
  EXPECT_NE(screen.find("UNSAVED"), std::string::npos) << screen;
  EXPECT_DOUBLE_EQ(s.calibration_of(1).center_us, 1505.0) << "not saved yet";
  t.keys({"s"});
  ASSERT_TRUE(t.shows("saved " + (s.dir / "sim.calibration.toml").string(), screen)) << screen;
  EXPECT_DOUBLE_EQ(s.calibration_of(1).center_us, 1565.0);
  EXPECT_TRUE(fs::exists(s.dir / "sim.calibration.toml.bak"));
  // Reverse the abdomen (the last row: up twice wraps round), then try to quit: unsaved, so it asks.
  t.keys({"Up", "Up", "r", "q"});
  ASSERT_TRUE(t.shows("unsaved marks", screen)) << screen;
  t.keys({"s"});
  ASSERT_TRUE(t.shows("exit=0 modes:", screen, 20s)) << screen;
  EXPECT_TRUE(s.calibration_of(9).reversed);
  // The terminal is back in its normal modes, and the joint was let go where it was.
  EXPECT_NE(screen.find("modes: icanon echo end"), std::string::npos) << screen;
  ASSERT_TRUE(s.pulse(1));
  EXPECT_NEAR(*s.pulse(1), 1565.0, 0.01);
}

TEST(BenchInteractive, EstopLatchesCutsPowerAndRefusesMovesUntilReset) {
  Sculpture s;
  Tmux t(s.dir.path(), window_command(s));
  ASSERT_TRUE(t.available()) << "tmux is missing: scripts/install-deps.sh installs it";
  std::string screen;
  ASSERT_TRUE(t.shows("left_fore_flap", screen)) << screen;
  t.keys({"PPage"});
  ASSERT_TRUE(t.shows("power ON", screen)) << screen;
  const pid_t pid = t.program_pid();
  ASSERT_GT(pid, 0);
  kill(pid, SIGUSR1);  // as in papilio run: latches the e-stop
  ASSERT_TRUE(t.shows("E-STOP: power cut", screen)) << screen;
  EXPECT_NE(screen.find("power off"), std::string::npos) << screen;
  EXPECT_NE(screen.find("e-stops 1"), std::string::npos) << screen;
  t.keys({"Right"});
  ASSERT_TRUE(t.shows("the e-stop is latched", screen)) << screen;
  t.keys({"R"});
  ASSERT_TRUE(t.shows("state: released", screen)) << screen;
  // What the reset did, and only that: it worked, so nothing says it was refused.
  ASSERT_TRUE(t.shows("reset: the e-stop is cleared", screen)) << screen;
  EXPECT_EQ(screen.find("refused"), std::string::npos) << screen;
  t.keys({"Right"});
  ASSERT_TRUE(t.shows("power ON", screen)) << "moves again after the reset\n" << screen;
  t.keys({"q"});
  ASSERT_TRUE(t.shows("exit=0 modes:", screen, 20s)) << screen;
  EXPECT_NE(screen.find("modes: icanon echo end"), std::string::npos) << screen;
}

// The tool on a bare pseudo-terminal: keys are bytes written to the master side, and Ctrl-C is the
// byte 0x03 that the terminal turns into SIGINT, as a real one does.
class Pty {
 public:
  explicit Pty(const std::vector<std::string>& args) {
    winsize ws{};
    ws.ws_row = 34;
    ws.ws_col = 120;
    EXPECT_EQ(openpty(&master_, &slave_, nullptr, nullptr, &ws), 0);
    tcgetattr(slave_, &initial_);
    pid_ = fork();
    if (pid_ == 0) {
      setsid();
      ioctl(slave_, TIOCSCTTY, 0);
      dup2(slave_, 0);
      dup2(slave_, 1);
      dup2(slave_, 2);
      ::close(master_);
      setenv("TERM", "xterm", 1);
      papilio::testing::exec_program(args);
    }
  }
  ~Pty() {
    if (!exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    ::close(master_);
    ::close(slave_);
  }
  /// Reads what the program drew so far (never blocks for long).
  const std::string& output() {
    pollfd p{master_, POLLIN, 0};
    char buf[4096];
    while (poll(&p, 1, 20) > 0 && (p.revents & POLLIN)) {
      const ssize_t n = ::read(master_, buf, sizeof buf);
      if (n <= 0) break;
      out_.append(buf, static_cast<std::size_t>(n));
    }
    return out_;
  }
  void type(const std::string& bytes) { (void)!::write(master_, bytes.data(), bytes.size()); }
  bool wait_exit(int& code) {
    int status = 0;
    const bool done = eventually(
        [&] {
          output();  // keep draining, or the program blocks writing to a full terminal
          return waitpid(pid_, &status, WNOHANG) == pid_;
        },
        20s);
    if (!done) return false;
    exited_ = true;
    code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    output();
    return true;
  }
  termios modes() const {
    termios t{};
    tcgetattr(slave_, &t);
    return t;
  }
  const termios& initial() const { return initial_; }
  pid_t pid() const { return pid_; }

 private:
  int master_ = -1, slave_ = -1;
  pid_t pid_ = -1;
  bool exited_ = false;
  termios initial_{};
  std::string out_;
};

TEST(BenchInteractive, CtrlCAfterAnEstopLeavesTheTerminalAsItWas) {
  Sculpture s;
  Pty pty({kBin, "bench", "--config", s.config(), "interactive"});
  ASSERT_TRUE(eventually([&] { return pty.output().find("left_fore_flap") != std::string::npos; }, 10s))
      << pty.output();
  ASSERT_TRUE(pty.initial().c_lflag & ICANON);
  EXPECT_FALSE(pty.modes().c_lflag & ICANON) << "curses switched the terminal to single keys";
  EXPECT_FALSE(pty.modes().c_lflag & ECHO);
  pty.type("L");  // a coarse jog: the bench takes power
  kill(pty.pid(), SIGUSR1);
  ASSERT_TRUE(eventually([&] { return pty.output().find("E-STOP") != std::string::npos; }, 10s)) << pty.output();
  pty.type("\x03");  // Ctrl-C
  int code = -1;
  ASSERT_TRUE(pty.wait_exit(code)) << "Ctrl-C did not end the tool";
  EXPECT_EQ(code, 0);
  const termios now = pty.modes();
  EXPECT_TRUE(now.c_lflag & ICANON) << "line editing not restored";
  EXPECT_TRUE(now.c_lflag & ECHO) << "echo not restored";
  EXPECT_EQ(now.c_lflag, pty.initial().c_lflag);
  EXPECT_EQ(now.c_iflag, pty.initial().c_iflag);
  EXPECT_EQ(now.c_oflag, pty.initial().c_oflag);
  // xterm's alternate screen was left after it was entered, and the cursor shown again.
  const std::string& out = pty.output();
  const auto enter = out.rfind("\x1b[?1049h"), leave = out.rfind("\x1b[?1049l");
  ASSERT_NE(enter, std::string::npos);
  ASSERT_NE(leave, std::string::npos);
  EXPECT_GT(leave, enter);
  EXPECT_NE(out.find("\x1b[?25h", enter), std::string::npos);
}

TEST(BenchInteractive, RefusesToRunWithoutATerminal) {
  Sculpture s;
  const auto r = run_process({kBin, "bench", "--config", s.config(), "interactive"}, s.dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("needs a terminal"), std::string::npos) << r.err;
}

}  // namespace

TEST(BenchInteractive, AtEightyByTwentyFourEveryColumnTheHelpAndAWrappedErrorsFixAreOnScreen) {
  Sculpture s;
  Tmux t(s.dir.path(), window_command(s), 80, 24);
  ASSERT_TRUE(t.available()) << "tmux is missing: scripts/install-deps.sh installs it";
  std::string screen;
  // The help's last line is drawn last: waiting for it, not for the first rows, keeps a screen
  // caught mid-draw (slow under qemu-user) from reading as a cut-off one.
  // The header's last columns and the help's last line: cut off at 80 columns before.
  ASSERT_TRUE(t.shows("s save  q quit", screen)) << screen;
  EXPECT_TRUE(std::regex_search(screen, std::regex(R"(pulse +feedbk +deg)"))) << screen;
  EXPECT_NE(screen.find("left_fore_flap"), std::string::npos) << screen;
  // A sweep is a move: "moving" while it runs, "holding" once stopped.
  t.keys({"Down", "w"});
  ASSERT_TRUE(t.shows("state: moving", screen)) << screen;
  t.keys({"Space"});
  ASSERT_TRUE(t.shows("state: holding", screen, 20s)) << screen;
  // The thorax (its max_deg, 45°, is 1990 µs, inside the envelope) up past it without force: the
  // refusal's fix, at its end, is still on screen.
  t.keys({"Up"});
  for (int i = 0; i < 14; ++i) t.keys({"PPage"});
  ASSERT_TRUE(t.shows_re(R"(Fix:[^\n]*\n?[^\n]*force)", screen, 20s)) << screen;
  std::istringstream rows(screen);
  for (std::string line; std::getline(rows, line);) EXPECT_LE(line.size(), 80u) << line;
  t.keys({"q"});
  ASSERT_TRUE(t.shows("exit=0 modes:", screen, 20s)) << screen;
}
