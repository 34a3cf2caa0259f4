#pragma once
// Runs a program as a user would and collects what it printed and its exit code (tests only).
#include <elf.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "slow_builds.hpp"

namespace papilio::testing {

struct ProcessResult {
  int exit_code = -1;  ///< -1 when killed by a signal
  int signal = 0;
  std::string out;
  std::string err;
};

inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// A fresh folder under the system temp dir, removed when the object goes.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "papilio-test-XXXXXX").string();
    path_ = mkdtemp(tmpl.data());
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// The ELF machine a program was built for (EM_X86_64, EM_AARCH64, ...), 0 if it is no ELF file.
inline int elf_machine(const char* path) {
  Elf64_Ehdr h{};  // e_machine sits at the same offset in 32- and 64-bit headers
  const int fd = open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return 0;
  const bool ok = read(fd, &h, sizeof h) == static_cast<ssize_t>(sizeof h);
  close(fd);
  return ok && std::memcmp(h.e_ident, ELFMAG, SELFMAG) == 0 ? h.e_machine : 0;
}

/// In a child: replaces the process with `args` (args[0] the program), or exits 127. In a cross
/// build the tests run under qemu-user (PAPILIO_TEST_EMULATOR, from tests/CMakeLists.txt), and the
/// host kernel cannot run a program built for the target, so such a program (papilio itself) goes
/// through the emulator too; host tools (python3, mbpoll) run as they are.
[[noreturn]] inline void exec_program(const std::vector<std::string>& args) {
  std::vector<std::string> cmd;
#ifdef PAPILIO_TEST_EMULATOR
  if (elf_machine(args[0].c_str()) == elf_machine("/proc/self/exe")) cmd.push_back(PAPILIO_TEST_EMULATOR);
#endif
  cmd.insert(cmd.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (const auto& a : cmd) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  execv(argv[0], argv.data());
  _exit(127);
}

/// What a shell command line puts before a program built here, as exec_program() does: the
/// emulator and a space in a cross build, else nothing.
inline std::string emulator_prefix() {
#ifdef PAPILIO_TEST_EMULATOR
  return std::string(PAPILIO_TEST_EMULATOR) + " ";
#else
  return {};
#endif
}

/// Starts `args` (args[0] the program) with stdout and stderr to files in `dir`. When
/// `signal_after_ms` > 0, sends `sig` after that delay (times emulation_slowdown()). Waits for the exit.
inline ProcessResult run_process(const std::vector<std::string>& args, const std::filesystem::path& dir,
                                 int signal_after_ms = 0, int sig = SIGINT, const std::filesystem::path& cwd = {}) {
  const auto out_path = dir / "stdout.txt";
  const auto err_path = dir / "stderr.txt";
  const pid_t pid = fork();
  if (pid == 0) {
    const int out = open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null = open("/dev/null", O_RDONLY);
    dup2(out, STDOUT_FILENO);
    dup2(err, STDERR_FILENO);
    dup2(null, STDIN_FILENO);
    if (!cwd.empty() && chdir(cwd.c_str()) != 0) _exit(127);
    exec_program(args);
  }
  if (signal_after_ms > 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(signal_after_ms * emulation_slowdown()));
    kill(pid, sig);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ProcessResult r;
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  r.out = read_file(out_path);
  r.err = read_file(err_path);
  return r;
}

}  // namespace papilio::testing
