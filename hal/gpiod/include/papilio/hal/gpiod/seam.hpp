#pragma once
// The thin seam between papilio's GPIO logic and libgpiod: a few libgpiod calls per method, no
// logic. Everything above it (chip and line lookup, active-low, debounce, edge to latch, the
// refusal messages) is papilio's and is unit tested against a fake seam; the two real seams
// (libgpiod v1.6 and v2) are tested against a real gpio-sim chip in the hardware lab.
//
// Levels here are physical (1 = high on the pin): papilio requests every line active-high and
// inverts active-low lines itself, so the inversion is tested and the same on both API versions.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace papilio::hal::gpiod {

/// The pin's internal pull resistor.
enum class Bias : std::uint8_t { as_is, disabled, pull_up, pull_down };

/// One line to request from the kernel.
struct LineRequest {
  std::string chip_path;  ///< /dev/gpiochipN
  unsigned offset = 0;
  std::string consumer;  ///< shown by gpioinfo as the line's user
  bool output = false;
  bool initial_high = false;  ///< output: the physical level from the moment of the request
  Bias bias = Bias::as_is;
  bool edges = false;  ///< input: report rising and falling edges
};

/// An edge as the kernel reported it: the physical level after it, and when (CLOCK_MONOTONIC, ns).
struct RawEdge {
  bool high = false;
  std::int64_t timestamp_ns = 0;
};

/// A chip as the seam found it.
struct ChipInfo {
  std::string path;   ///< /dev/gpiochipN
  std::string name;   ///< gpiochipN
  std::string label;  ///< the driver's label, e.g. pinctrl-bcm2711
  unsigned lines = 0;
  int error = 0;  ///< errno when it could not be opened (EACCES: permission), else 0
};

/// A requested line; released when destroyed.
class Line {
 public:
  virtual ~Line() = default;
  /// The physical level; 0 or -errno.
  virtual int get(bool& high) = 0;
  /// Drives the physical level (outputs); 0 or -errno.
  virtual int set(bool high) = 0;
  /// A descriptor that polls readable when edges are pending (-1 without edges).
  virtual int event_fd() const = 0;
  /// Reads up to `max` pending edges (call once event_fd() is readable); their count or -errno.
  virtual int read_edges(RawEdge* out, int max) = 0;
};

/// The GPIO chips of the system, through one libgpiod version.
class Seam {
 public:
  virtual ~Seam() = default;
  /// e.g. "libgpiod 1.6.3 (v1 API)".
  virtual std::string version() const = 0;
  /// Every /dev/gpiochip*, opened or with the errno that stopped it.
  virtual std::vector<ChipInfo> chips() = 0;
  /// The offset of the line called `name` on the chip, or -errno (-ENOENT: no such line).
  virtual int find_line(const std::string& chip_path, const std::string& name) = 0;
  /// Who holds the line now (empty when it is free or unnamed).
  virtual std::string consumer(const std::string& chip_path, unsigned offset) = 0;
  /// Requests the line; null with `error` = errno (EBUSY: another consumer has it) on failure.
  virtual std::unique_ptr<Line> request(const LineRequest& request, int& error) = 0;
};

/// Makes the seam of the libgpiod this program was linked with.
using SeamMaker = std::unique_ptr<Seam> (*)();

/// Called by a seam variant's object file at static initialisation (see hal/gpiod/CMakeLists.txt:
/// a program links exactly one variant, because v1 and v2 share their C symbol names).
bool register_libgpiod(SeamMaker maker, const char* api);
/// The linked libgpiod's seam, or null when the program was built without one.
std::unique_ptr<Seam> make_libgpiod_seam();
/// "v1" or "v2" for the linked variant, empty when none is.
std::string linked_libgpiod_api();

/// The /dev/gpiochip* device paths, sorted by chip number (shared by both seams).
std::vector<std::string> gpiochip_paths();

}  // namespace papilio::hal::gpiod
