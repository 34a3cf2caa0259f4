#pragma once
// `papilio check`: what a config describes, and whether it can work.
#include "papilio/app/config/settings.hpp"

namespace papilio::app {

/// Prints the settings' report to stdout; returns false (after printing why) when they cannot work.
bool print_check(const Settings& settings);

}  // namespace papilio::app
