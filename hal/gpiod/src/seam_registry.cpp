// Which libgpiod the program was linked with: the seam variant registers itself (seam_v1.cpp or
// seam_v2.cpp, linked as an object library into the program that uses it).
#include <algorithm>
#include <filesystem>
#include <string>

#include "papilio/hal/gpiod/seam.hpp"

namespace papilio::hal::gpiod {

namespace {
struct Registered {
  SeamMaker maker = nullptr;
  const char* api = "";
};
Registered& registered() {
  static Registered r;  // function-local: safe from the static initialisation order
  return r;
}
}  // namespace

bool register_libgpiod(SeamMaker maker, const char* api) {
  registered() = {maker, api};
  return true;
}

std::unique_ptr<Seam> make_libgpiod_seam() { return registered().maker ? registered().maker() : nullptr; }

std::string linked_libgpiod_api() { return registered().api; }

std::vector<std::string> gpiochip_paths() {
  namespace fs = std::filesystem;
  std::vector<std::pair<long, std::string>> found;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/dev", ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("gpiochip", 0) != 0 || name.size() == 8) continue;
    const std::string num = name.substr(8);
    if (!std::all_of(num.begin(), num.end(), [](char c) { return c >= '0' && c <= '9'; })) continue;
    found.emplace_back(std::stol(num), e.path().string());
  }
  std::sort(found.begin(), found.end());
  std::vector<std::string> out;
  for (auto& f : found) out.push_back(std::move(f.second));
  return out;
}

}  // namespace papilio::hal::gpiod
