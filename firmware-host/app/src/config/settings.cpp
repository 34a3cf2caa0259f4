#include "papilio/app/config/settings.hpp"

#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>

#include "papilio/app/files/read_file.hpp"
#include "papilio/configfile/parse.hpp"
#include "papilio/control/safety_io.hpp"
#include "papilio/show/e131.hpp"
#include "papilio/show/sacn_sender.hpp"

namespace papilio::app {

using flight::Vec3;

namespace {

void read_maneuver(ConfigSection& m, Settings& s) {
  flight::ManeuverParams& p = s.flight.maneuver;
  p.u_max_mps = m.get_double("u_max_mps", p.u_max_mps, 0.05, 50.0, "m/s");
  p.sigma_steepness = m.get_double("sigma_steepness", p.sigma_steepness, 0.1, 100.0);
  p.sigma_midpoint = m.get_double("sigma_midpoint", p.sigma_midpoint, 0.0, 1.0);
  p.window_cycles = static_cast<int>(m.get_int("window_cycles", p.window_cycles, 1, flight::Maneuver::kMaxWindow));
  p.blend_cycle_fraction = m.get_double("blend_cycle_fraction", p.blend_cycle_fraction, 0.01, 1.0);
  p.blend_max_s = m.get_double("blend_max_s", p.blend_max_s, 0.001, 10.0, "s");
  p.max_update_interval_s = m.get_double("max_update_interval_s", p.max_update_interval_s, 0.01, 60.0, "s");
  s.manual_speed = m.get_optional_double("speed", 0.0, 1.0);
  s.tempo = m.get_double("tempo", s.tempo, 0.0, 3.0);

  std::vector<std::string_view> names(flight::kAngleNames.begin(), flight::kAngleNames.end());
  for (int i = 0; i < flight::kAngleCount; ++i) {
    auto sec = m.section(flight::kAngleNames[i]);
    if (!sec) continue;
    flight::AngleParams& a = p.angle[i];
    a.freq_max_hz = sec->get_double("freq_max_hz", a.freq_max_hz, 0.0, 60.0, "Hz");
    a.amp_pp_deg = sec->get_double("amp_pp_deg", a.amp_pp_deg, 0.0, 180.0, "deg");
    a.phase_deg = sec->get_double("phase_deg", a.phase_deg, -360.0, 360.0, "deg");
    a.mean_deg = sec->get_double("mean_deg", a.mean_deg, -90.0, 90.0, "deg");
    const std::string follows = sec->get_choice("follows", flight::kAngleNames[static_cast<int>(a.follows)], names);
    a.follows = *flight::angle_from_name(follows);
    sec->finish();
  }
  // An angle may follow only an angle that has its own accumulator: one hop, no cycles.
  for (int i = 0; i < flight::kAngleCount; ++i) {
    const int src = static_cast<int>(p.angle[i].follows);
    if (src != i && static_cast<int>(p.angle[src].follows) != src) {
      auto sec = m.section(flight::kAngleNames[i]);
      const std::string msg = fmt::format(
          "follows \"{}\", which itself follows \"{}\". Fix: follow \"{}\" directly, or give \"{}\" its own "
          "accumulator (follows = \"{}\")",
          flight::kAngleNames[src], flight::kAngleNames[static_cast<int>(p.angle[src].follows)],
          flight::kAngleNames[static_cast<int>(p.angle[src].follows)], flight::kAngleNames[src],
          flight::kAngleNames[src]);
      if (sec) sec->fail("follows", msg);
      m.fail(flight::kAngleNames[i], msg);
    }
    if (src == i && p.angle[i].freq_max_hz <= 0.0 && p.angle[i].amp_pp_deg > 0.0) {
      auto sec = m.section(flight::kAngleNames[i]);
      const std::string msg =
          "has its own accumulator but freq_max_hz = 0, so it would never move. Fix: set freq_max_hz, or "
          "follows = \"gamma\"";
      if (sec) sec->fail("freq_max_hz", msg);
      m.fail(flight::kAngleNames[i], msg);
    }
  }
  m.finish();
}

void read_flight(ConfigSection& f, Settings& s) {
  flight::FlightParams& p = s.flight;
  p.species = *flight::species_from_name(f.get_choice("species", "monarch", {"monarch", "swallowtail"}));
  p.mass_kg = f.get_double("mass_kg", 0.0, 0.0, 0.1, "kg");
  p.wing_area_m2 = f.get_double("wing_area_m2", 0.0, 0.0, 0.1, "m²");
  p.wing_triangles = static_cast<int>(f.get_int("wing_triangles", p.wing_triangles, 4, 200000));
  if (p.wing_triangles % 2 != 0)
    f.fail("wing_triangles", fmt::format("{} is odd, but left and right wings are mirror images. Fix: use {}",
                                         p.wing_triangles, p.wing_triangles + 1));
  p.lift_model = *flight::lift_model_from_name(f.get_choice("lift_model", "paper", {"paper", "dickinson"}));
  p.air_density_kgpm3 = f.get_double("air_density_kgpm3", p.air_density_kgpm3, 0.1, 2.0, "kg/m³");
  p.gravity_mps2.z() = -f.get_double("gravity_mps2", -p.gravity_mps2.z(), 0.0, 30.0, "m/s²");
  p.wind_mps = f.get_vec3("wind_mps", p.wind_mps, -20.0, 20.0, "m/s");
  p.dt_s = f.get_double("step_s", p.dt_s, 1e-5, 0.01, "s");
  p.seed = static_cast<std::uint64_t>(f.get_int("seed", static_cast<long long>(p.seed), 0, INT64_MAX));
  p.attraction_force_n = f.get_double("attraction_force_n", p.attraction_force_n, 0.0, 10.0, "N");
  p.sensory_range_m = f.get_double("sensory_range_m", p.sensory_range_m, 0.01, 1000.0, "m");
  p.max_yaw_rate_dps = f.get_double("max_yaw_rate_dps", p.max_yaw_rate_dps, 1.0, 100000.0, "deg/s");
  p.heading_time_constant_s = f.get_double("heading_time_constant_s", p.heading_time_constant_s, 0.0, 10.0, "s");
  p.altitude_hold_gain = f.get_double("altitude_hold_gain", p.altitude_hold_gain, 0.0, 100.0, "1/s²");
  p.altitude_hold_max_mps2 = f.get_double("altitude_hold_max_mps2", p.altitude_hold_max_mps2, 0.0, 50.0, "m/s²");
  p.attraction_wander = f.get_double("attraction_wander", p.attraction_wander, 0.0, 0.9);
  p.attraction_wander_period_s =
      f.get_double("attraction_wander_period_s", p.attraction_wander_period_s, 0.1, 3600.0, "s");
  p.glide_rate_per_s = f.get_double("glide_rate_per_s", p.glide_rate_per_s, 0.0, 10.0, "1/s");
  p.glide_min_s = f.get_double("glide_min_s", p.glide_min_s, 0.05, 60.0, "s");
  p.glide_max_s = f.get_double("glide_max_s", p.glide_max_s, 0.05, 60.0, "s");
  if (p.glide_max_s < p.glide_min_s)
    f.fail("glide_max_s", fmt::format("{:g} is below glide_min_s ({:g}). Fix: make it at least glide_min_s",
                                      p.glide_max_s, p.glide_min_s));
  p.glide_min_speed_mps = f.get_double("glide_min_speed_mps", p.glide_min_speed_mps, 0.0, 100.0, "m/s");
  p.glide_end_speed_mps = f.get_double("glide_end_speed_mps", p.glide_end_speed_mps, 0.0, 100.0, "m/s");
  p.glide_max_drop_m = f.get_double("glide_max_drop_m", p.glide_max_drop_m, 0.0, 100.0, "m");
  p.glide_attraction_share = f.get_double("glide_attraction_share", p.glide_attraction_share, 0.0, 1.0);
  if (f.has("ground_z_m") && f.get_bool("ground", true) == false) {
    f.fail("ground_z_m", "is set but ground = false. Fix: remove one of them");
  }
  const bool ground = f.get_bool("ground", true);
  p.ground_z_m = ground ? std::optional<double>(f.get_double("ground_z_m", 0.0, -1000.0, 1000.0, "m")) : std::nullopt;
  if (auto v = f.section("vortex")) {
    p.vortex_gain_n = v->get_double("gain_n", p.vortex_gain_n, 0.0, 10.0, "N");
    p.vortex_scale_m = v->get_vec3("scale_m", p.vortex_scale_m, 1e-3, 1e4, "m");
    p.vortex_scroll_per_s = v->get_vec3("scroll_per_s", p.vortex_scroll_per_s, -100.0, 100.0, "1/s");
    v->finish();
  }
  f.finish();
}

// [target] mode = "path": a spline through path_points_m, followed by its closest point plus a
// look-ahead (docs/model.md §3, "Path mode").
void read_target_path(ConfigSection& t, flight::FlightParams& p) {
  for (const char* key : {"keypoints_m", "point_m", "loop"})
    if (t.has(key))
      t.fail(key, fmt::format("is for mode = \"keypoints\", but mode = \"path\". Fix: remove it{}",
                              std::string_view(key) == "loop" ? ", and say path_loop = true or false"
                                                              : ", and give the path as path_points_m"));
  flight::PathParams& path = p.path;
  path.mode = flight::TargetMode::path;
  if (!t.has("path_points_m"))
    t.fail("path_points_m", "is missing, but mode = \"path\" follows it. Fix: path_points_m = [[x, y, z], ...], "
                            "at least 3 points for a looped Catmull-Rom path (docs/config.md, [target])");
  path.spline.points = *t.get_vec3_list("path_points_m", -1e4, 1e4, 2, "m");
  path.spline.kind =
      *flight::spline_kind_from_name(t.get_choice("path_kind", "catmull-rom", {"catmull-rom", "bezier"}));
  path.spline.loop = t.get_bool("path_loop", true);
  if (const std::string why = flight::spline_problem(path.spline); !why.empty())
    t.fail("path_points_m",
           fmt::format("({} points, {}, {}) {}", path.spline.points.size(), flight::to_string(path.spline.kind),
                       path.spline.loop ? "looped" : "open", why));
  path.lookahead_m = t.get_double("lookahead_m", path.lookahead_m, 0.01, 100.0, "m");
  // The target is at most lookahead_m from the closest point (a chord is no longer than its arc), so
  // a look-ahead within the sensory range keeps a butterfly on the path pulled.
  if (path.lookahead_m >= p.sensory_range_m)
    t.fail("lookahead_m", fmt::format("is {:g} m, not less than the sensory range of {:g} m, so a butterfly on the "
                                      "path would not feel its target. Fix: a look-ahead of a tenth of the range "
                                      "or so (docs/flight-tuning.md), or raise [flight] sensory_range_m",
                                      path.lookahead_m, p.sensory_range_m));
  path.arrival_radius_m = t.get_double("arrival_radius_m", path.arrival_radius_m, 0.001, 100.0, "m");
  p.start_position_m = t.get_vec3("start_m", path.spline.points.front(), -1e4, 1e4, "m");
  const flight::SampledSpline curve(path.spline);
  const double at = curve.closest(p.start_position_m).s;
  const Vec3 first =
      curve.point_at(path.spline.loop ? at + path.lookahead_m : std::min(at + path.lookahead_m, curve.length()));
  if ((first - p.start_position_m).norm() > p.sensory_range_m)
    t.fail("start_m", fmt::format("is {:.2f} m from its first target on the path, beyond the sensory range of {:g} "
                                  "m. Fix: start closer to the path, or raise [flight] sensory_range_m",
                                  (first - p.start_position_m).norm(), p.sensory_range_m));
}

void read_target_keypoints(ConfigSection& t, flight::FlightParams& p) {
  p.path.mode = flight::TargetMode::keypoints;  // a butterfly's own keypoints, under a room that flies a path
  for (const char* key : {"path_points_m", "path_kind", "path_loop", "lookahead_m"})
    if (t.has(key))
      t.fail(key, "is for mode = \"path\", but mode is \"keypoints\" (the default). Fix: set mode = \"path\" "
                  "to follow a spline, or remove it");
  auto keypoints = t.get_vec3_list("keypoints_m", -1e4, 1e4, 1, "m");
  const bool has_point = t.has("point_m");
  if (keypoints && has_point)
    t.fail("point_m", "and keypoints_m are both set. Fix: a flower is point_m, a path is keypoints_m; keep one");
  if (has_point) keypoints = std::vector<Vec3>{t.get_vec3("point_m", Vec3::Zero(), -1e4, 1e4, "m")};
  if (keypoints) p.path.keypoints = *keypoints;
  p.path.arrival_radius_m = t.get_double("arrival_radius_m", p.path.arrival_radius_m, 0.001, 100.0, "m");
  p.path.loop = t.get_bool("loop", p.path.loop);
  p.start_position_m = t.get_vec3("start_m", p.path.keypoints.front(), -1e4, 1e4, "m");
  // Keypoints farther apart than the sensory range leave the butterfly unattracted (docs/model.md §6).
  const auto& k = p.path.keypoints;
  for (std::size_t i = 0; i + 1 < k.size() + (p.path.loop && k.size() > 2 ? 1 : 0); ++i) {
    const Vec3& a = k[i];
    const Vec3& b = k[(i + 1) % k.size()];
    if ((b - a).norm() > p.sensory_range_m)
      t.fail("keypoints_m",
             fmt::format("keypoints {} and {} are {:.2f} m apart, beyond the sensory range of {:g} m, so "
                         "nothing would pull the butterfly on. Fix: add a keypoint between them, or raise "
                         "[flight] sensory_range_m",
                         i + 1, (i + 1) % k.size() + 1, (b - a).norm(), p.sensory_range_m));
  }
  if ((k.front() - p.start_position_m).norm() > p.sensory_range_m)
    t.fail("start_m", fmt::format("is {:.2f} m from the first keypoint, beyond the sensory range of {:g} m. "
                                  "Fix: start closer, or raise [flight] sensory_range_m",
                                  (k.front() - p.start_position_m).norm(), p.sensory_range_m));
}

// [target], or a [[butterfly]]'s own target table (band: null, the room's band is everyone's).
void read_target(ConfigSection& t, flight::FlightParams& p, std::array<double, 2>* band) {
  const bool path = t.get_choice("mode", "keypoints", {"keypoints", "path"}) == "path";
  if (path) read_target_path(t, p);
  else read_target_keypoints(t, p);
  p.start_heading_deg = t.get_double("start_heading_deg", p.start_heading_deg, -360.0, 360.0, "deg");
  if (band) *band = t.get_range("altitude_band_m", *band, -1e4, 1e4, "m");
  t.finish();
}

bool valid_name(const std::string& n) {
  if (n.empty() || n.size() > 40) return false;
  return std::all_of(n.begin(), n.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'; });
}

// [flock]: the rules that hold a flock together and apart, and its threads (docs/flock.md).
void read_flock(ConfigSection& f, Settings& s) {
  flight::FlockingParams& r = s.flocking;
  r.min_separation_m = f.get_double("min_separation_m", r.min_separation_m, 0.01, 10.0, "m");
  r.separation_range_m = f.get_double("separation_range_m", r.separation_range_m, 0.01, 100.0, "m");
  if (r.separation_range_m <= r.min_separation_m)
    f.fail("separation_range_m",
           fmt::format("{:g} m is not beyond min_separation_m ({:g} m), so separation would never "
                       "act before the hard minimum. Fix: about three times min_separation_m",
                       r.separation_range_m, r.min_separation_m));
  r.separation_mps2 = f.get_double("separation_mps2", r.separation_mps2, 0.0, 1000.0, "m/s²");
  r.neighbour_range_m = f.get_double("neighbour_range_m", r.neighbour_range_m, 0.0, 100.0, "m");
  r.alignment_per_s = f.get_double("alignment_per_s", r.alignment_per_s, 0.0, 100.0, "1/s");
  r.cohesion_per_s2 = f.get_double("cohesion_per_s2", r.cohesion_per_s2, 0.0, 100.0, "1/s²");
  r.max_steering_mps2 = f.get_double("max_steering_mps2", r.max_steering_mps2, 0.0, 1000.0, "m/s²");
  r.max_speed_mps = f.get_double("max_speed_mps", r.max_speed_mps, 0.1, 1000.0, "m/s");
  r.place_per_s2 = f.get_double("place_per_s2", r.place_per_s2, 0.0, 1000.0, "1/s²");
  r.place_max_mps2 = f.get_double("place_max_mps2", r.place_max_mps2, 0.0, 1000.0, "m/s²");
  s.flock_threads = static_cast<int>(f.get_int("worker_threads", s.flock_threads, 1, flight::WorkerPool::kMaxThreads));
  f.finish();
}

// A [[bus]]'s or [[butterfly]]'s `name`: a plain name (`example` in the fix), not one of `taken`'s
// (`twice` says so); the table is named after it in later messages.
template <class Table>
std::string read_table_name(ConfigSection& t, std::string_view kind, std::string_view example,
                            const std::vector<Table>& taken, std::string_view twice) {
  std::string name = t.get_string("name", "");
  if (!valid_name(name))
    t.fail("name", fmt::format("is missing or not a plain name. Fix: give each [[{}]] a name of letters, digits, _ "
                               "or -, e.g. name = \"{}\"",
                               kind, example));
  t.rename(fmt::format("{} \"{}\"", kind, name));
  for (const Table& other : taken)
    if (other.name == name) t.fail("name", fmt::format("\"{}\" {}. Fix: rename one", name, twice));
  return name;
}

// One [[butterfly]]: what it has of its own over the room's [flight], [maneuver] and [target].
void read_butterfly(ConfigSection& b, Settings& s, std::size_t index) {
  ButterflySettings bs;
  bs.line = b.line();
  bs.name = read_table_name(b, "butterfly", "b01", s.butterflies, "names two butterflies");
  flight::FlightParams& p = bs.flight;
  p = s.flight;
  p.species =
      *flight::species_from_name(b.get_choice("species",
                                              s.flight.species == flight::Species::monarch ? "monarch" : "swallowtail",
                                              {"monarch", "swallowtail"}));
  p.mass_kg = b.get_double("mass_kg", s.flight.mass_kg, 0.0, 0.1, "kg");
  p.wing_area_m2 = b.get_double("wing_area_m2", s.flight.wing_area_m2, 0.0, 0.1, "m²");
  p.wing_triangles = static_cast<int>(b.get_int("wing_triangles", s.flight.wing_triangles, 4, 200000));
  if (p.wing_triangles % 2 != 0)
    b.fail("wing_triangles", fmt::format("{} is odd, but left and right wings are mirror images. Fix: use {}",
                                         p.wing_triangles, p.wing_triangles + 1));
  // Each its own restlessness and glides by default: the room's seed moved on by its place.
  p.seed = static_cast<std::uint64_t>(b.get_int("seed", static_cast<long long>((s.flight.seed + index + 1) & INT64_MAX),
                                                0, INT64_MAX));
  if (auto t = b.section("target")) {
    for (const char* key : {"path_offset_m", "start_along_m", "leader"})
      if (b.has(key))
        b.fail(key, "is for a butterfly that shares the room's [target], but this one has a target of its own. "
                    "Fix: remove it, or the butterfly's target table");
    read_target(*t, p, nullptr);
  } else {
    // The room's target, perhaps moved beside it (a lane of a shared path), started where it says.
    const Vec3 offset = b.get_vec3("path_offset_m", Vec3::Zero(), -1e4, 1e4, "m");
    if (offset != Vec3::Zero()) {
      p.path = flight::offset_path(p.path, offset);
      p.start_position_m += offset;
    }
    if (b.has("start_along_m")) {
      if (p.path.mode != flight::TargetMode::path)
        b.fail("start_along_m", "places the butterfly along a path, but the room's [target] flies keypoints. Fix: "
                                "set start_m instead, or [target] mode = \"path\"");
      p.start_position_m = flight::point_along(p.path, b.get_double("start_along_m", 0.0, 0.0, 1e6, "m"));
    }
    if (p.path.mode == flight::TargetMode::keypoints)
      p.path.first_keypoint =
          static_cast<int>(b.get_int("first_keypoint", 1, 1, static_cast<long long>(p.path.keypoints.size()))) - 1;
    bs.leader = b.get_string("leader", "");
    if (!bs.leader.empty()) {
      if (p.path.mode != flight::TargetMode::path)
        b.fail("leader", "keeps a place on a shared path, but the room's [target] flies keypoints. Fix: [target] "
                         "mode = \"path\", or remove leader");
      bs.place.behind_m = b.get_double("behind_m", 0.5, -1e4, 1e4, "m");
    }
  }
  p.start_position_m = b.get_vec3("start_m", p.start_position_m, -1e4, 1e4, "m");
  p.start_heading_deg = b.get_double("start_heading_deg", p.start_heading_deg, -360.0, 360.0, "deg");
  b.finish();
  s.butterflies.push_back(std::move(bs));
}

void read_butterflies(ConfigSection& top, Settings& s) {
  auto tables = top.section_array("butterfly");
  if (tables.size() > static_cast<std::size_t>(flight::Flock::kMaxButterflies))
    tables[flight::Flock::kMaxButterflies].fail(
        "name", fmt::format("is butterfly {}, more than a flock holds ({}). Fix: split the flock over two papilio "
                            "hosts (docs/show-control.md, the conductor)",
                            tables.size(), flight::Flock::kMaxButterflies));
  for (std::size_t i = 0; i < tables.size(); ++i) read_butterfly(tables[i], s, i);
  // Leaders by name, now that every butterfly is known; the flock checks the rest (no cycles needed:
  // a place is kept behind the leader's progress, whatever the leader keeps).
  for (std::size_t i = 0; i < s.butterflies.size(); ++i) {
    ButterflySettings& b = s.butterflies[i];
    if (b.leader.empty()) continue;
    const auto it = std::find_if(s.butterflies.begin(), s.butterflies.end(),
                                 [&](const ButterflySettings& o) { return o.name == b.leader; });
    if (it == s.butterflies.end() || it == s.butterflies.begin() + static_cast<long>(i))
      tables[i].fail("leader", fmt::format("\"{}\" is {}. Fix: name another [[butterfly]] of this config", b.leader,
                                           it == s.butterflies.end() ? "no [[butterfly]]" : "this butterfly"));
    b.place.leader = static_cast<int>(it - s.butterflies.begin());
  }
  // Two starts closer than the flock's minimum distance could never be separated without a jump.
  for (std::size_t i = 0; i < s.butterflies.size(); ++i)
    for (std::size_t k = 0; k < i; ++k) {
      const double d = (s.butterflies[i].flight.start_position_m - s.butterflies[k].flight.start_position_m).norm();
      if (d < s.flocking.min_separation_m)
        tables[i].fail("start_m", fmt::format("is {:.3f} m from butterfly \"{}\"'s start, closer than [flock] "
                                              "min_separation_m ({:g} m). Fix: start them farther apart",
                                              d, s.butterflies[k].name, s.flocking.min_separation_m));
    }
}

void read_buses(ConfigSection& top, Settings& s, const hal::BusBackendRegistry& backends) {
  const std::vector<std::string_view> types = backends.types();
  for (ConfigSection& b : top.section_array("bus")) {
    BusSettings bus;
    bus.line = b.line();
    bus.name = read_table_name(b, "bus", "servos", s.buses, "is used by two buses");
    bus.type = b.get_choice("type", "", types);
    if (bus.type.empty()) {
      std::string list;
      for (std::size_t i = 0; i < types.size(); ++i)
        list += fmt::format("{}\"{}\"", i == 0 ? "" : i + 1 == types.size() ? " or " : ", ", types[i]);
      b.fail("type", fmt::format("is missing. Fix: type = {} (docs/config.md, [[bus]])", list));
    }
    // A bus that is not critical may fail on its own while the others fly on (docs/flock.md).
    bus.critical = b.get_bool("critical", true);
    bus.backend = backends.find(bus.type);
    bus.config = bus.backend->read(b, bus.name, bus.type);  // beside the backend, in hal/<backend>/ or sim/
    bus.channels = bus.config->channel_count();
    b.finish();
    s.buses.push_back(bus);
  }
}

void read_joints(ConfigSection& top, Settings& s) {
  std::vector<std::string_view> names(flight::kAngleNames.begin(), flight::kAngleNames.end());
  std::map<std::pair<int, int>, std::string> used_channels;
  for (ConfigSection& j : top.section_array("joint")) {
    control::JointSpec js;
    js.name = j.get_string("name", "");
    if (!valid_name(js.name))
      j.fail("name", "is missing or not a plain name. Fix: name = \"left_fore_flap\" (letters, digits, _ or -)");
    // In a flock a joint belongs to a butterfly, and is named within it: "b01.left_fore_flap"
    // everywhere outside its table (the bench, the calibration, messages).
    if (!s.butterflies.empty()) {
      const std::string owner = j.get_string("butterfly", s.butterflies.size() == 1 ? s.butterflies.front().name : "");
      const auto it = std::find_if(s.butterflies.begin(), s.butterflies.end(),
                                   [&](const ButterflySettings& b) { return b.name == owner; });
      if (it == s.butterflies.end())
        j.fail("butterfly", owner.empty() ? "is missing, and the config has several [[butterfly]] tables. Fix: name "
                                            "the butterfly this joint moves, e.g. butterfly = \"b01\""
                                          : fmt::format("\"{}\" is not a [[butterfly]] name. Fix: use one of the "
                                                        "butterflies' names",
                                                        owner));
      js.butterfly = static_cast<int>(it - s.butterflies.begin());
      js.local_name = js.name;
      js.name = it->name + "." + js.name;
    } else if (j.has("butterfly")) {
      j.fail("butterfly", "names a butterfly, but the config has no [[butterfly]] table: it flies one. Fix: remove "
                          "it, or add the [[butterfly]] tables of a flock (docs/flock.md)");
    }
    j.rename(fmt::format("joint \"{}\"", js.name));
    for (const auto& other : s.joints)
      if (other.name == js.name) j.fail("name", fmt::format("\"{}\" names two joints. Fix: rename one", js.name));
    const std::string angle = j.get_choice("angle", "", names);
    if (angle.empty())
      j.fail("angle", "is missing. Fix: name the maneuvering angle it follows, e.g. angle = \"gamma\"");
    js.source = *flight::angle_from_name(angle);
    js.side = j.get_choice("side", "center", {"left", "right", "center"});
    js.sign = js.side == "right" ? -1.0 : 1.0;
    js.offset_deg = j.get_double("offset_deg", 0.0, -180.0, 180.0, "deg");
    js.gain = j.get_double("gain", 1.0, 0.0, 10.0);
    if (s.buses.empty())
      j.fail("bus", "has no bus to go to. Fix: add a [[bus]] (e.g. name = \"servos\", type = \"sim\")");
    const std::string bus = j.get_string("bus", s.buses.front().name);
    const auto it = std::find_if(s.buses.begin(), s.buses.end(), [&](const BusSettings& b) { return b.name == bus; });
    if (it == s.buses.end())
      j.fail("bus", fmt::format("\"{}\" is not a [[bus]] name. Fix: use one of the buses' names", bus));
    js.bus = static_cast<int>(it - s.buses.begin());
    if (!j.has("channel")) j.fail("channel", fmt::format("is missing. Fix: channel = 0 .. {}", it->channels - 1));
    js.channel = static_cast<int>(j.get_int("channel", 0, 0, it->channels - 1));
    const auto key = std::make_pair(js.bus, js.channel);
    if (used_channels.count(key))
      j.fail("channel", fmt::format("{} on bus \"{}\" is already joint \"{}\". Fix: give each joint its own channel",
                                    js.channel, bus, used_channels[key]));
    used_channels[key] = js.name;
    js.min_deg = j.get_double("min_deg", js.min_deg, -180.0, 0.0, "deg");
    js.max_deg = j.get_double("max_deg", js.max_deg, 0.0, 180.0, "deg");
    if (js.max_deg - js.min_deg < 1.0)
      j.fail("max_deg", "leaves less than 1° of travel. Fix: widen min_deg .. max_deg");
    js.max_velocity_dps = j.get_double("max_velocity_dps", js.max_velocity_dps, 1.0, 100000.0, "deg/s");
    js.max_accel_dps2 = j.get_double("max_accel_dps2", js.max_accel_dps2, 1.0, 1e7, "deg/s²");
    js.park_deg = j.get_optional_double("park_deg", js.min_deg, js.max_deg, "deg");
    const double home = control::home_degrees(js, s.flight.maneuver);
    if (home < js.min_deg || home > js.max_deg)
      j.fail("offset_deg", fmt::format("puts the rest pose at {:.1f}°, outside min_deg .. max_deg ({:g} .. {:g}). Fix: "
                                       "change offset_deg or the limits",
                                       home, js.min_deg, js.max_deg));
    j.finish();
    s.joints.push_back(js);
    s.joint_lines.push_back(j.line());
  }
}

void read_safety(ConfigSection& f, Settings& s) {
  control::LoopParams& p = s.safety;
  p.bus_timeout_s = f.get_double("bus_timeout_s", p.bus_timeout_s, 0.001, 60.0, "s");
  p.bus_rate_warn_fraction = f.get_double("bus_rate_warn_fraction", p.bus_rate_warn_fraction, 0.0, 1.0);
  p.bus_rate_stop_fraction = f.get_double("bus_rate_stop_fraction", p.bus_rate_stop_fraction, 0.0, 1.0);
  if (p.bus_rate_warn_fraction > 0.0 && p.bus_rate_stop_fraction > p.bus_rate_warn_fraction)
    f.fail("bus_rate_stop_fraction", fmt::format("{:g} is above bus_rate_warn_fraction ({:g}): a bus would stop the "
                                                 "sculpture before it was warned about. Fix: lower it, or raise the "
                                                 "other",
                                                 p.bus_rate_stop_fraction, p.bus_rate_warn_fraction));
  p.bus_rate_window_s = f.get_double("bus_rate_window_s", p.bus_rate_window_s, 0.1, 60.0, "s");
  p.stall_s = f.get_double("stall_s", p.stall_s, 0.001, 60.0, "s");
  p.max_consecutive_overruns =
      static_cast<int>(f.get_int("max_consecutive_overruns", p.max_consecutive_overruns, 1, 100000));
  p.tracking_error_deg = f.get_double("tracking_error_deg", p.tracking_error_deg, 0.1, 360.0, "deg");
  p.tracking_timeout_s = f.get_double("tracking_timeout_s", p.tracking_timeout_s, 0.0, 60.0, "s");
  p.following_ratio = f.get_double("following_ratio", p.following_ratio, 0.0, 0.95);
  p.homing_fraction = f.get_double("homing_fraction", p.homing_fraction, 0.01, 1.0);
  p.homing_min_s = f.get_double("homing_min_s", p.homing_min_s, 0.0, 600.0, "s");
  p.stopping_fraction = f.get_double("stopping_fraction", p.stopping_fraction, 0.01, 1.0);
  p.stopping_min_s = f.get_double("stopping_min_s", p.stopping_min_s, 0.0, 600.0, "s");
  p.restart_after_reset = f.get_bool("restart_after_reset", p.restart_after_reset);
  p.preview_s = f.get_double("preview_s", p.preview_s, 0.0, 2.0, "s");
  control::LimiterParams& l = s.limiter;
  l.margin = f.get_double("limit_margin", l.margin, 0.1, 1.0);
  l.tempo_scale = f.get_double("limit_tempo_scale", l.tempo_scale, 0.0, 1.0);
  l.trade = f.get_double("limit_trade", l.trade, 0.0, 1.0);
  // The first papilio's limiter slowed the flapping to fit a larger stroke, so faster flight
  // flapped slower. Its keys still load (checked as they were), and say what took their place.
  auto replaced = [&](const char* key) {
    s.warnings.push_back(
        fmt::format("{}:{}: [safety] {} is no longer used: the performed frequency now rises with speed, and "
                    "limit_trade (0.25) sets what gives way beyond the servos' envelope (1: the stroke stays and the "
                    "flapping slows, as limit_prefer = \"tempo\" did). Fix: remove it",
                    f.file(), f.line_of(key), key));
  };
  if (f.has("limit_prefer")) {
    f.get_choice("limit_prefer", "tempo", {"tempo", "amplitude"});
    replaced("limit_prefer");
  }
  if (f.has("min_tempo_scale")) {
    f.get_double("min_tempo_scale", 0.0, 0.0, 1.0);
    replaced("min_tempo_scale");
  }
  f.finish();
}

}  // namespace

void check_loop_rate(const Settings& s) {
  for (const BusSettings& b : s.buses) {
    const double most = b.config->frame_rate_bound_hz();
    const auto excess = control::rate_excess(s.period_s(), most, b.name);  // the rule SafetyIo::open applies
    if (!excess) continue;
    // Without a [loop] section the loop runs at the default period: point at the bus instead.
    const bool set = s.loop.period_line > 0;
    std::string text = *excess;
    if (!set) text.insert(text.find(" s asks") + 2, " (the default)");
    throw ConfigError(s.file, set ? s.loop.period_line : b.line, "loop.period_s",
                      fmt::format("{}. Fix: {} period_s to at least {:.4g} s", text,
                                  set ? "raise" : "add a [loop] section with", 1.0 / most));
  }
}

flight::FlockParams Settings::flock_params() const {
  flight::FlockParams f;
  f.room = flight;
  f.rules = flocking;
  bool places = false;
  for (const ButterflySettings& b : butterflies) {
    f.butterflies.push_back(b.flight);
    places = places || b.place.leader >= 0;
  }
  if (places)
    for (const ButterflySettings& b : butterflies) f.places.push_back(b.place);
  return f;
}

Settings load_settings(const std::string& path, const hal::BusBackendRegistry& backends) {
  Settings s =
      parse_settings(read_regular_file(path, "the config", "name a config file, e.g. config/sim.toml"), path, backends);
  // The calibration lives in its own file beside the config, written only by papilio bench.
  std::error_code ec;
  s.calibration_found = std::filesystem::exists(s.calibration_file, ec);
  if (s.calibration_found) s.calibration = load_calibration(s.calibration_file, s.joints, &s.warnings);
  return s;
}

Settings parse_settings(std::string_view text, const std::string& path, const hal::BusBackendRegistry& backends) {
  toml::table root;
  try {
    root = configfile::parse_toml(text, path);
  } catch (const toml::parse_error& e) {
    const int line = static_cast<int>(e.source().begin.line);
    if (line == 0)
      throw ConfigError(path, 0, "", fmt::format("cannot read the config: {}. Fix: check the path", e.description()));
    throw ConfigError(path, line, "",
                      fmt::format("not valid TOML: {}. Fix: correct the syntax on that line", e.description()));
  }
  Settings s;
  s.file = path;
  ConfigSection top(path, "", &root, 1);
  const std::string calibration = top.get_string("calibration_file", "");

  // Sections are read in an order that lets later ones check against earlier ones.
  if (auto f = top.section("flight")) read_flight(*f, s);
  if (auto m = top.section("maneuver")) read_maneuver(*m, s);
  if (auto t = top.section("target")) read_target(*t, s.flight, &s.altitude_band_m);
  auto loop = top.section("loop");
  if (loop) {
    s.loop.period_line = loop->line();
    if (loop->has("period_s")) s.loop.period_line = loop->line_of("period_s");
    s.safety.period_s = loop->get_double("period_s", s.safety.period_s, 1e-4, 1.0, "s");
    s.loop.status_interval_s = loop->get_double("status_interval_s", s.loop.status_interval_s, 0.01, 3600.0, "s");
    s.loop.realtime = loop->get_bool("realtime", s.loop.realtime);
    s.loop.rt_priority = static_cast<int>(loop->get_int("rt_priority", s.loop.rt_priority, 1, 99));
    s.loop.lock_memory = loop->get_bool("lock_memory", s.loop.lock_memory);
    loop->finish();
  }
  // The loop runs whole model steps per tick, so the trace is the same at any pace.
  const double substeps = s.period_s() / s.flight.dt_s;
  if (substeps < 0.5 || std::abs(substeps - std::round(substeps)) > 1e-6) {
    const std::string msg = fmt::format(
        "{:g} s is not a whole number of model steps ([flight] step_s = {:g} s). Fix: use a multiple of the "
        "step, e.g. period_s = {:g}",
        s.period_s(), s.flight.dt_s, std::max(1.0, std::round(substeps)) * s.flight.dt_s);
    if (loop) loop->fail("period_s", msg);
    top.fail("loop", msg);
  }
  if (auto t = top.section("trace")) {
    s.trace.path = t->get_string("path", "");
    s.trace.every_ticks = static_cast<int>(t->get_int("every_ticks", s.trace.every_ticks, 1, 1000000));
    t->finish();
  }
  // A flock's butterflies take the room's flight, maneuver and target; the triggers then address them.
  if (auto f = top.section("flock")) read_flock(*f, s);
  read_butterflies(top, s);
  if (auto f = top.section("safety")) read_safety(*f, s);
  s.gpio.file = path;
  if (auto g = top.section("gpio")) read_gpio(*g, s);  // gpio_settings.cpp
  // The show-control inputs (docs/show-control.md): nothing listens unless a section is there.
  if (auto n = top.section("sacn")) show::read_sacn(*n, s.show);
  if (auto n = top.section("artnet")) show::read_artnet(*n, s.show);
  if (auto n = top.section("osc")) show::read_osc(*n, s.show);
  if (auto n = top.section("sacn_out")) show::read_sacn_out(*n, s.show);  // papilio as the conductor
  // The live panel (docs/panel.md): off unless [panel] names where it listens.
  if (auto n = top.section("panel")) panel::read_panel(*n, s.panel);
  read_buses(top, s, backends);
  read_joints(top, s);
  top.finish();
  if (s.joints.size() > static_cast<std::size_t>(control::kMaxJoints))
    throw ConfigError(path, s.joint_lines[static_cast<std::size_t>(control::kMaxJoints)], "joint",
                      fmt::format("is joint {}, more than one papilio drives ({}). Fix: drive the rest from a second "
                                  "papilio, as a direct node of this one's [sacn_out] (docs/show-control.md)",
                                  s.joints.size(), control::kMaxJoints));
  // The direct personality carries one butterfly a universe: a conductor's butterfly with the most
  // joints sets its slots, and a node is one butterfly.
  std::vector<int> per_butterfly(static_cast<std::size_t>(s.butterfly_count()), 0);
  for (const control::JointSpec& j : s.joints) ++per_butterfly[static_cast<std::size_t>(j.butterfly)];
  show::fit_direct(s.show, *std::max_element(per_butterfly.begin(), per_butterfly.end()), path);
  if (!s.butterflies.empty()) {
    for (auto [in, section] : {std::pair{&s.show.sacn, "sacn"}, std::pair{&s.show.artnet, "artnet"}})
      if (in->patch.enabled && in->patch.personality == show::Personality::direct)
        throw ConfigError(path, in->line, std::string(section) + ".personality",
                          fmt::format("is \"direct\", which drives one butterfly's joints, but this config flies a "
                                      "flock of {}. Fix: give each board of the flock a config of its own butterfly "
                                      "(docs/show-control.md), or personality = \"control\"",
                                      s.butterflies.size()));
    const auto& o = s.show.sacn_out;
    if (o.enabled && (s.butterfly_count() > show::ConductorFrame::kMaxButterflies ||
                      o.universe + s.butterfly_count() - 1 > show::e131::kUniverseMax))
      throw ConfigError(path, o.line, "sacn_out.universe",
                        fmt::format("{} with a universe a butterfly makes {} .. {}, past what one conductor sends ({} "
                                    "universes, up to {}). Fix: a lower universe, or split the flock over two "
                                    "conductors",
                                    o.universe, o.universe, o.universe + s.butterfly_count() - 1,
                                    show::ConductorFrame::kMaxButterflies, show::e131::kUniverseMax));
  }
  // An empty file (a power cut's zero-length copy, say) would give a service that drives nothing
  // for ever, and is never restarted: a config must drive at least one joint.
  if (s.joints.empty())
    throw ConfigError(path, 0, "",
                      fmt::format("drives nothing: it has no [[joint]]{}. Fix: add the sculpture's [[bus]] and "
                                  "[[joint]] tables (docs/config.md), or start from config/sim.toml",
                                  s.buses.empty() ? " and no [[bus]]" : ""));
  check_loop_rate(s);

  // Where the calibration lives: its own file beside the config (load_settings reads it).
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(path).parent_path();
  fs::path cal = calibration.empty() ? fs::path(path).replace_extension(".calibration.toml") : fs::path(calibration);
  if (cal.is_relative() && !calibration.empty()) cal = dir / cal;
  s.calibration_file = cal.string();
  s.calibration = nominal_calibrations(s.joints);
  return s;
}

}  // namespace papilio::app
