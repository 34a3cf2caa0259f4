#include "papilio/app/config/check.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <thread>
#include <vector>

#include "papilio/control/limiter.hpp"
#include "papilio/control/performer.hpp"
#include "papilio/flight/flock.hpp"
#include "papilio/flight/worker_pool.hpp"

namespace papilio::app {

namespace {

// What the servos perform across the model's speeds (docs/flight-tuning.md, "What the servos
// perform"): the curve an artist tunes with limit_tempo_scale and limit_trade.
void print_performance_curve(const Settings& s, const control::MotionLimiter& limiter, const std::string& tightest) {
  const flight::ManeuverParams& m = s.flight.maneuver;
  const control::Performer performer(m, limiter);
  const int flap = flight::accumulator_of(m, flight::Angle::gamma);
  std::printf("motion     the flap performs, in steady flight (tempo %g; limit_tempo_scale %s, limit_trade %g;\n"
              "           %s sets the envelope):\n",
              s.tempo,
              s.limiter.tempo_scale > 0.0 ? fmt::format("{:g}", s.limiter.tempo_scale).c_str()
                                          : fmt::format("auto = {:.3f}", limiter.tempo_scale(flap)).c_str(),
              s.limiter.trade, tightest.empty() ? "no joint" : tightest.c_str());
  std::printf("  %-10s %8s %10s   %8s %10s\n", "speed m/s", "model Hz", "model pp°", "servo Hz", "servo pp°");
  for (int k = 1; k <= 10; ++k) {
    const double norm = 0.1 * k;
    const double sigma = flight::logistic(norm, m.sigma_steepness, m.sigma_midpoint);
    double hz = 0.0, level = 0.0;
    performer.steady_flap(norm, s.tempo, hz, level);
    std::printf("  %-10.2f %8.2f %10.1f   %8.2f %10.1f\n", norm * m.u_max_mps,
                m.angle[flap].freq_max_hz * sigma * s.tempo, m.angle[1].amp_pp_deg * sigma, hz,
                m.angle[1].amp_pp_deg * level);
  }
  if (s.limiter.trade >= 0.5)
    std::printf("           note: limit_trade %g >= 0.5: beyond the envelope faster flight flaps slower\n",
                s.limiter.trade);
}

// The butterflies of a flock, the rules between them and the threads they step on.
void print_flock(const Settings& s) {
  const flight::FlockingParams& r = s.flocking;
  std::printf("flock      %zu butterflies on %d thread%s: never closer than %g m, separation within %g m, alignment "
              "and cohesion within %g m\n",
              s.butterflies.size(), s.flock_threads, s.flock_threads == 1 ? "" : "s", r.min_separation_m,
              r.separation_range_m, r.neighbour_range_m);
  std::printf("  %-12s %-11s %9s %6s  %-24s %s\n", "name", "species", "triangles", "joints", "start (m)", "target");
  for (std::size_t b = 0; b < s.butterflies.size(); ++b) {
    const ButterflySettings& bs = s.butterflies[b];
    const flight::FlightParams& f = bs.flight;
    long joints = 0;
    for (const control::JointSpec& j : s.joints) joints += j.butterfly == static_cast<int>(b) ? 1 : 0;
    const std::string target =
        f.path.mode == flight::TargetMode::path
            ? fmt::format("path{}",
                          bs.leader.empty() ? "" : fmt::format(", {:g} m behind {}", bs.place.behind_m, bs.leader))
            : fmt::format("{} keypoint{}", f.path.keypoints.size(), f.path.keypoints.size() == 1 ? "" : "s");
    std::printf("  %-12s %-11s %9d %6ld  (%6.2f, %6.2f, %5.2f)    %s\n", bs.name.c_str(),
                std::string(flight::species_info(f.species).name).c_str(), f.wing_triangles, joints,
                f.start_position_m.x(), f.start_position_m.y(), f.start_position_m.z(), target.c_str());
  }
}

// What one tick's flight costs on this machine: the model's steps for every butterfly (the flock on
// its threads), timed for up to kBudgetTicks ticks or about half a second. The rest of a tick (the
// joints, the buses' hand-over) is small beside it (benchmarks/control_bench).
constexpr int kBudgetTicks = 200;
constexpr double kBudgetWarnShare = 0.5;  // more than half the period: overruns under any load

bool print_budget(const Settings& s) {
  const int substeps = static_cast<int>(std::lround(s.period_s() / s.flight.dt_s));
  std::optional<flight::FlightModel> one;
  std::unique_ptr<flight::Flock> flock;
  std::unique_ptr<flight::WorkerPool> pool;
  if (s.butterflies.empty()) {
    one.emplace(s.flight);
  } else {
    flock = std::make_unique<flight::Flock>(s.flock_params());
    if (s.flock_threads > 1) pool = std::make_unique<flight::WorkerPool>(s.flock_threads);
  }
  auto tick = [&] {
    for (int k = 0; k < substeps; ++k) {
      if (one) one->step();
      else if (pool) flock->step(*pool);
      else flock->step();
    }
  };
  for (int k = 0; k < 10; ++k) tick();  // past the first steps' cold caches
  std::vector<double> ms;
  const auto start = std::chrono::steady_clock::now();
  for (int k = 0; k < kBudgetTicks; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    tick();
    const auto t1 = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    if (std::chrono::duration<double>(t1 - start).count() > 0.5) break;
  }
  std::sort(ms.begin(), ms.end());
  const double p50 = ms[ms.size() / 2], p99 = ms[std::min(ms.size() - 1, ms.size() * 99 / 100)];
  const double period_ms = s.period_s() * 1e3;
  const unsigned cores = std::max(1U, std::thread::hardware_concurrency());
  std::printf("budget     on this machine (%u core%s) the flight of a tick takes %.2f ms (p50; p99 %.2f ms) of its "
              "%g ms: %.0f%%\n",
              cores, cores == 1 ? "" : "s", p50, p99, period_ms, 100.0 * p50 / period_ms);
  if (p50 <= kBudgetWarnShare * period_ms) return true;
  fmt::print(stderr,
             "papilio check: warning: the flight takes {:.0f}% of each tick here, more than {:.0f}%: under load the "
             "loop would overrun, and stop. Fix: fewer [flight] wing_triangles{}, or a longer [loop] period_s\n",
             100.0 * p50 / period_ms, 100.0 * kBudgetWarnShare,
             s.butterflies.empty() || static_cast<unsigned>(s.flock_threads) >= cores
                 ? ""
                 : fmt::format(", more [flock] worker_threads (up to {})", cores));
  return false;
}

// Each bus's load: the frames the loop sends against what the bus sustains, and its bytes a tick.
void print_bus_loads(const Settings& s) {
  const double hz = 1.0 / s.period_s();
  for (std::size_t b = 0; b < s.buses.size(); ++b) {
    const BusSettings& bus = s.buses[b];
    std::vector<int> channels, butterflies;
    for (const control::JointSpec& j : s.joints) {
      if (j.bus != static_cast<int>(b)) continue;
      channels.push_back(j.channel);
      if (std::find(butterflies.begin(), butterflies.end(), j.butterfly) == butterflies.end())
        butterflies.push_back(j.butterfly);
    }
    const double most = bus.config->frame_rate_bound_hz();
    const int bytes = bus.config->frame_bytes();
    std::string carries = fmt::format("{} joint{}", channels.size(), channels.size() == 1 ? "" : "s");
    if (!s.butterflies.empty() && !butterflies.empty())
      carries += fmt::format(" of {}", butterflies.size() == 1
                                           ? s.butterflies[static_cast<std::size_t>(butterflies.front())].name
                                           : fmt::format("{} butterflies", butterflies.size()));
    std::printf("  %-12s %s; %g frames/s of the %.0f it sustains (%.0f%%); %s%s\n", bus.name.c_str(), carries.c_str(),
                hz, most, 100.0 * hz / most,
                bytes > 0 ? fmt::format("{} bytes a tick ({:.1f} kB/s)", bytes, bytes * hz / 1e3).c_str()
                          : "no wire (simulated)",
                bus.critical ? "" : "; not critical: it may fail alone");
  }
}

}  // namespace

bool print_check(const Settings& s) {
  const flight::FlightParams& f = s.flight;
  const flight::Wings wings = flight::build_wings(f.species, f.wing_triangles, f.wing_area());
  const flight::ManeuverParams& m = f.maneuver;
  std::printf("config %s: ok\n", s.file.c_str());
  std::printf("butterfly  %s, mass %.3g g, wing area %.3g cm² (%d triangles; fore-wing span %.1f mm)\n",
              std::string(flight::species_info(f.species).name).c_str(), f.mass() * 1e3, wings.total_area() * 1e4,
              wings.triangle_count(), wings.fore.span() * 1e3);
  std::printf("model      step %g ms, lift model %s, F_att %g N (%.1f body weights), sensory range %g m, seed %llu\n",
              f.dt_s * 1e3, f.lift_model == flight::LiftModel::paper ? "paper" : "dickinson", f.attraction_force_n,
              f.attraction_force_n / (f.mass() * -f.gravity_mps2.z()), f.sensory_range_m,
              static_cast<unsigned long long>(f.seed));
  std::printf("angles     (u_max %g m/s)\n", m.u_max_mps);
  for (int i = 0; i < flight::kAngleCount; ++i) {
    const flight::AngleParams& a = m.angle[i];
    const int src = static_cast<int>(a.follows);
    const std::string freq =
        src == i ? fmt::format("own 0-{:g} Hz", a.freq_max_hz) : fmt::format("follows {}", flight::kAngleNames[src]);
    std::printf("  %-6s %-16s stroke 0-%5.1f deg p-p  phase %6.1f  mean %6.1f\n",
                std::string(flight::kAngleNames[i]).c_str(), freq.c_str(), a.amp_pp_deg, a.phase_deg, a.mean_deg);
  }
  if (f.path.mode == flight::TargetMode::path) {
    const flight::SplineSpec& c = f.path.spline;
    const flight::SampledSpline curve(c);
    std::printf("path       %s, %s, %zu points, %.2f m long, look-ahead %g m, end radius %g m, altitude band "
                "%g..%g m\n",
                std::string(flight::to_string(c.kind)).c_str(), c.loop ? "looped" : "open", c.points.size(),
                curve.length(), f.path.lookahead_m, f.path.arrival_radius_m, s.altitude_band_m[0],
                s.altitude_band_m[1]);
    const auto anchors = flight::spline_anchors(c);
    for (std::size_t i = 0; i < anchors.size(); ++i)
      std::printf("  %2zu  (%6.2f, %6.2f, %5.2f) m  at %6.2f m along\n", i + 1, anchors[i].x(), anchors[i].y(),
                  anchors[i].z(), curve.anchor_s(static_cast<int>(i)));
  } else {
    const auto& k = f.path.keypoints;
    std::printf("path       %zu keypoint%s, arrival radius %g m, %s, altitude band %g..%g m\n", k.size(),
                k.size() == 1 ? "" : "s", f.path.arrival_radius_m, f.path.loop ? "loops" : "open", s.altitude_band_m[0],
                s.altitude_band_m[1]);
    for (std::size_t i = 0; i < k.size(); ++i)
      std::printf("  %2zu  (%6.2f, %6.2f, %5.2f) m\n", i + 1, k[i].x(), k[i].y(), k[i].z());
  }
  std::printf("loop       period %g ms (%g Hz, %d model steps a tick)\n", s.period_s() * 1e3, 1.0 / s.period_s(),
              static_cast<int>(std::lround(s.period_s() / f.dt_s)));
  bool ok = true;
  if (!s.butterflies.empty()) {
    print_flock(s);
    print_budget(s);  // a warning, not a failure: the same config may run on a faster board
  }
  for (const BusSettings& b : s.buses) {
    // Each backend knows its rate (a Modbus bus's follows from its line rate and frame sizes) and
    // what to say of its link.
    const double max_hz = b.config->frame_rate_bound_hz();
    std::printf("bus        \"%s\": %s, %d channels, up to %g frames/s\n", b.name.c_str(), b.type.c_str(), b.channels,
                max_hz);
    std::printf("           %s\n", std::string(b.backend->summary).c_str());
    for (const std::string& line : b.config->describe()) std::printf("           %s\n", line.c_str());
  }
  if (!s.joints.empty()) {
    std::printf("buses      load a tick, at %g Hz:\n", 1.0 / s.period_s());
    print_bus_loads(s);
  }
  // The live panel (docs/panel.md): where it listens, or that it is off.
  std::printf("panel      %s\n", panel::describe(s.panel).c_str());
  // The show-control inputs (docs/show-control.md): where each listens, or that none does.
  const std::vector<std::string> show_lines = show::describe(s.show);
  for (std::size_t i = 0; i < show_lines.size(); ++i)
    std::printf("%s %s\n", i == 0 ? "show      " : "          ", show_lines[i].c_str());
  // load_settings refuses such a loop already; settings made otherwise get the same check.
  try {
    check_loop_rate(s);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "papilio check: config error: %s\n", e.what());
    ok = false;
  }
  if (!s.joints.empty()) {
    const control::MotionLimiter limiter(s.joints, m, control::sampled_limits(s.limiter, s.period_s()));
    std::printf("calibration %s%s\n", s.calibration_file.c_str(),
                s.calibration_found ? "" : " (not found: every joint uses the nominal 1500 µs ± 11.1 µs/°)");
    std::printf("joints     feasibility: the highest flapping frequency each joint can follow at its full stroke,\n"
                "           inside %.0f%% of its velocity and acceleration limits (the model flaps up to %g Hz)\n",
                s.limiter.margin * 100.0, m.angle[static_cast<int>(m.angle[1].follows)].freq_max_hz * s.tempo);
    std::printf("  %-18s %-6s %-7s %4s  %15s  %9s %9s  %-20s %s\n", "name", "angle", "side", "ch", "limits (deg)",
                "vmax °/s", "amax °/s²", "pulse min/ctr/max µs", "follows up to");
    double worst = 1e300;
    std::string worst_name;
    for (std::size_t j = 0; j < s.joints.size(); ++j) {
      const control::JointSpec& js = s.joints[j];
      const control::Calibration& c = s.calibration[j];
      const double fmax = limiter.max_frequency_hz(j);
      const double level = limiter.max_level(j);
      const std::string follows =
          std::isfinite(fmax)
              ? fmt::format("{:.2f} Hz{}", fmax, level < 1.0 ? fmt::format(" at {:.0f}% stroke", level * 100) : "")
              : "(does not move)";
      if (fmax < worst) worst = fmax, worst_name = js.name;
      std::printf("  %-18s %-6s %-7s %4d  %6.1f .. %6.1f  %9.0f %9.0f  %4.0f/%4.0f/%4.0f%-5s %s%s\n", js.name.c_str(),
                  std::string(flight::kAngleNames[static_cast<int>(js.source)]).c_str(), js.side.c_str(), js.channel,
                  js.min_deg, js.max_deg, js.max_velocity_dps, js.max_accel_dps2, c.min_us, c.center_us, c.max_us,
                  c.reversed ? " rev" : (c.nominal ? " nom" : ""), follows.c_str(),
                  js.gain != 1.0 ? fmt::format(" (gain {:g})", js.gain).c_str() : "");
    }
    print_performance_curve(s, limiter, worst_name);
  }
  return ok;
}

}  // namespace papilio::app
