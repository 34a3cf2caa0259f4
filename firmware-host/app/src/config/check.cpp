#include "papilio/app/config/check.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstdio>

#include "papilio/control/limiter.hpp"
#include "papilio/control/performer.hpp"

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
  for (const BusSettings& b : s.buses) {
    // Each backend knows its rate (a Modbus bus's follows from its line rate and frame sizes) and
    // what to say of its link.
    const double max_hz = b.config->frame_rate_bound_hz();
    std::printf("bus        \"%s\": %s, %d channels, up to %g frames/s\n", b.name.c_str(), b.type.c_str(), b.channels,
                max_hz);
    std::printf("           %s\n", std::string(b.backend->summary).c_str());
    for (const std::string& line : b.config->describe()) std::printf("           %s\n", line.c_str());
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
