#include "papilio/app/run/panel_model.hpp"

#include <algorithm>

#include "papilio/flight/spline.hpp"

#ifndef PAPILIO_VERSION
#define PAPILIO_VERSION "0.0.0"
#endif

namespace papilio::app {

namespace {

std::vector<std::array<double, 2>> vertices(const flight::WingMesh& w) {
  std::vector<std::array<double, 2>> out;
  for (const auto& v : w.vertices) out.push_back({v.x(), v.y()});
  return out;
}

std::array<double, 3> xyz(const flight::Vec3& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

panel::PanelModel panel_model(const Settings& s, const flight::FlightModel& model, bool lockstep) {
  panel::PanelModel m;
  m.version = PAPILIO_VERSION;
  m.config = s.file;
  m.species = std::string(flight::species_info(s.flight.species).name);
  m.period_s = s.period_s();
  m.lockstep = lockstep;
  for (const BusSettings& b : s.buses) {
    m.bus_names.push_back(b.name);
    m.bus_types.push_back(b.type);
  }
  for (const control::JointSpec& j : s.joints)
    m.joints.push_back({j.name, std::string(flight::kAngleNames[static_cast<std::size_t>(j.source)]), j.side, j.gain,
                        j.min_deg, j.max_deg});
  for (const flight::Vec3& k : s.flight.path.keypoints) m.keypoints.push_back(xyz(k));
  for (const ButterflySettings& b : s.butterflies) m.butterflies.push_back(b.name);
  if (s.flight.path.mode == flight::TargetMode::path) {
    const flight::SampledSpline curve(s.flight.path.spline);
    // A point every 5 cm, at most 400: enough to draw the curve, small enough to send.
    const int n = std::clamp(static_cast<int>(curve.length() / 0.05), 2, 400);
    for (int i = 0; i <= n; ++i) m.path.push_back(xyz(curve.point_at(curve.length() * i / n)));
  }
  const flight::Wings& w = model.wings();
  const auto fv = vertices(w.fore), hv = vertices(w.hind);
  m.mesh_json = panel::mesh_json(fv, w.fore.triangles, hv, w.hind.triangles, xyz(w.fore_root), xyz(w.hind_root));
  return m;
}

panel::PanelControls panel_controls(const Settings& s, std::optional<double> speed, double tempo) {
  panel::PanelControls c;
  c.show.levels.speed = speed;
  c.show.levels.tempo = tempo;
  if (speed) c.manual_speed = *speed;
  c.joints = static_cast<int>(std::min<std::size_t>(s.joints.size(), c.gain.size()));
  for (std::size_t j = 0; j < static_cast<std::size_t>(c.joints); ++j) c.gain[j] = s.joints[j].gain;
  return c;
}

}  // namespace papilio::app
