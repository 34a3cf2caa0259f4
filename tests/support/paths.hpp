#pragma once
// The files the tests use, from the folders CMake gives each test program (tests only).
#include <string>

namespace papilio::testing {

#ifdef PAPILIO_SOURCE_DIR
/// The default simulated sculpture, as `make run` flies it.
inline const std::string kSim = std::string(PAPILIO_SOURCE_DIR) + "/config/sim.toml";
#endif
#ifdef PAPILIO_BINARY
/// The papilio binary of this build.
inline const std::string kBin = PAPILIO_BINARY;
#endif

}  // namespace papilio::testing
