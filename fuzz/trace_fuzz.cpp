// Fuzz target "trace": a trace CSV through `papilio plot` (plot_svg: the reader, the cycle search
// and the drawing, from memory) and through `papilio motion` (its reader and the analysis), a
// flock's trace (a butterfly column) included. Each refuses it with a runtime_error that says why,
// or draws it, or measures it.
#include <sstream>
#include <stdexcept>

#include "fuzz.hpp"
#include "papilio/app/tools/motion.hpp"
#include "papilio/app/tools/plot.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string input(papilio::fuzz::text(data, size));
  try {
    std::istringstream csv{input};
    const std::string svg = papilio::app::plot_svg(csv, "fuzz.csv");
    papilio::fuzz::require(svg.find("</svg>") != std::string::npos, "a drawn trace is a whole SVG");
    papilio::fuzz::note("drawn");
  } catch (const std::runtime_error& e) {
    papilio::fuzz::note(e.what());
    papilio::fuzz::require(*e.what() != '\0', "a refused trace says why");
  }
  try {
    std::istringstream csv{input};
    const auto report = papilio::app::analyse_motion(papilio::app::read_motion_trace(csv, "fuzz.csv"));
    papilio::fuzz::require(!papilio::app::motion_table(report).empty(), "a measured trace has a report");
    papilio::fuzz::note("measured");
  } catch (const std::runtime_error& e) {
    papilio::fuzz::note(e.what());
    papilio::fuzz::require(*e.what() != '\0', "a refused trace says why");
  }
  return 0;
}
