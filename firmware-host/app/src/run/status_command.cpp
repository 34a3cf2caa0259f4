// `papilio status`: what the running service is doing (supervisor state, buses and their fault
// counters, overruns, uptime), from the status file it rewrites once a second (status.hpp).
#include <ctime>
#include <memory>
#include <string>

#include "papilio/app/commands.hpp"
#include "papilio/app/run/status.hpp"

namespace papilio::app {

void register_status(CLI::App& app, int& exit_code) {
  auto file = std::make_shared<std::string>();
  auto* status = app.add_subcommand(
      "status", "Show the running service: supervisor state, buses and their fault counters, overruns, uptime");
  status->add_option("--file", *file,
                     "The status file (default: $RUNTIME_DIRECTORY/status.toml, else /run/papilio/status.toml)");
  status->callback([file, &exit_code] {
    exit_code = print_status(file->empty() ? default_status_file() : std::filesystem::path(*file),
                             static_cast<std::int64_t>(std::time(nullptr)));
  });
}

}  // namespace papilio::app
