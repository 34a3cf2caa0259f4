#include "papilio/flight/wing.hpp"

#include <algorithm>
#include <cmath>
#include <queue>
#include <stdexcept>

namespace papilio::flight {

namespace {

constexpr std::array<SpeciesInfo, 2> kSpecies{{
    {"monarch", 26e-4, 0.428e-3, 2096},
    {"swallowtail", 28e-4, 0.34e-3, 4132},
}};

using Outline = std::vector<Eigen::Vector2d>;

// Planforms traced by eye from photographs, in units of the fore-wing span. Each is an open polyline
// from the leading edge at the root, round the tip, back to the inner margin at the root. They are
// star-shaped about the root (the polar angle grows monotonically), so a fan from the root
// triangulates them without overlap.
Outline monarch_fore() {
  return {{0.05, 0.02}, {0.08, 0.25}, {0.08, 0.5},  {0.05, 0.75},  {0.0, 0.92},   {-0.08, 1.0}, {-0.18, 0.98},
          {-0.3, 0.85}, {-0.4, 0.68}, {-0.46, 0.5}, {-0.48, 0.32}, {-0.42, 0.16}, {-0.3, 0.05}, {-0.15, 0.0}};
}
Outline monarch_hind() {
  return {{0.05, 0.05},  {0.1, 0.3},    {0.05, 0.5},  {-0.05, 0.62}, {-0.2, 0.68}, {-0.35, 0.64},
          {-0.48, 0.52}, {-0.55, 0.36}, {-0.55, 0.2}, {-0.45, 0.06}, {-0.3, 0.0}};
}
Outline swallowtail_fore() {
  return {{0.05, 0.02}, {0.08, 0.3},  {0.06, 0.6},  {0.02, 0.85}, {-0.05, 1.0},  {-0.14, 1.02}, {-0.22, 0.95},
          {-0.3, 0.8},  {-0.36, 0.6}, {-0.38, 0.4}, {-0.34, 0.2}, {-0.25, 0.06}, {-0.12, 0.0}};
}
Outline swallowtail_hind() {  // with the tail between 155° and 162°
  return {{0.05, 0.05},  {0.08, 0.3},  {0.0, 0.5},   {-0.15, 0.6}, {-0.3, 0.58}, {-0.42, 0.5},
          {-0.52, 0.42}, {-0.8, 0.36}, {-0.85, 0.3}, {-0.62, 0.2}, {-0.5, 0.1},  {-0.3, 0.0}};
}

double polyline_fan_area(const Outline& o) {
  double a = 0.0;
  for (std::size_t k = 0; k + 1 < o.size(); ++k) a += 0.5 * std::abs(o[k].x() * o[k + 1].y() - o[k].y() * o[k + 1].x());
  return a;
}

double tri_area(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const Eigen::Vector2d u = b - a;
  const Eigen::Vector2d v = c - a;
  return 0.5 * std::abs(u.x() * v.y() - u.y() * v.x());
}

// Fans the outline from the root, then splits the largest triangle across its longest edge until
// there are exactly `count`. Longest-edge bisection keeps the triangles well shaped; the T-junctions
// it leaves do not matter, because each triangle is only a force element.
// Fewer triangles than the outline has edges: keep evenly spaced outline points.
Outline coarsen(Outline outline, int count) {
  if (static_cast<int>(outline.size()) - 1 <= count) return outline;
  Outline coarse;
  const int n = count + 1;
  for (int k = 0; k < n; ++k) {
    const std::size_t idx = static_cast<std::size_t>(std::lround(static_cast<double>(k) *
                                                                 static_cast<double>(outline.size() - 1) / (n - 1)));
    coarse.push_back(outline[idx]);
  }
  return coarse;
}

WingMesh triangulate(const Outline& outline, int count, double scale) {
  if (count < 1 || static_cast<int>(outline.size()) - 1 > count)
    throw std::invalid_argument("coarsen the outline to the triangle count first");
  WingMesh m;
  m.vertices.push_back({0.0, 0.0});
  for (const auto& p : outline) m.vertices.push_back(p * scale);
  for (int k = 1; k + 1 < static_cast<int>(m.vertices.size()); ++k) m.triangles.push_back({0, k, k + 1});

  auto area_of = [&](int t) {
    const auto& tr = m.triangles[t];
    return tri_area(m.vertices[tr[0]], m.vertices[tr[1]], m.vertices[tr[2]]);
  };
  // Ties are broken by index so the mesh is the same on every machine.
  using Item = std::pair<double, int>;
  auto cmp = [](const Item& a, const Item& b) {
    return a.first < b.first || (a.first == b.first && a.second > b.second);
  };
  std::priority_queue<Item, std::vector<Item>, decltype(cmp)> heap(cmp);
  for (int t = 0; t < static_cast<int>(m.triangles.size()); ++t) heap.push({area_of(t), t});
  while (static_cast<int>(m.triangles.size()) < count) {
    const int t = heap.top().second;
    heap.pop();
    auto tr = m.triangles[t];
    int longest = 0;
    double best = -1.0;
    for (int e = 0; e < 3; ++e) {
      const double len = (m.vertices[tr[(e + 1) % 3]] - m.vertices[tr[e]]).squaredNorm();
      if (len > best) best = len, longest = e;
    }
    const int a = tr[longest];
    const int b = tr[(longest + 1) % 3];
    const int c = tr[(longest + 2) % 3];
    const int mid = static_cast<int>(m.vertices.size());
    m.vertices.push_back(0.5 * (m.vertices[a] + m.vertices[b]));
    m.triangles[t] = {a, mid, c};
    m.triangles.push_back({mid, b, c});
    heap.push({area_of(t), t});
    heap.push({area_of(static_cast<int>(m.triangles.size()) - 1), static_cast<int>(m.triangles.size()) - 1});
  }
  for (const auto& tr : m.triangles) {
    const Eigen::Vector2d c = (m.vertices[tr[0]] + m.vertices[tr[1]] + m.vertices[tr[2]]) / 3.0;
    m.cx.push_back(static_cast<float>(c.x()));
    m.cy.push_back(static_cast<float>(c.y()));
    m.area.push_back(static_cast<float>(tri_area(m.vertices[tr[0]], m.vertices[tr[1]], m.vertices[tr[2]])));
  }
  return m;
}

}  // namespace

const SpeciesInfo& species_info(Species s) { return kSpecies[static_cast<int>(s)]; }

std::optional<Species> species_from_name(std::string_view name) {
  if (name == "monarch") return Species::monarch;
  if (name == "swallowtail") return Species::swallowtail;
  return std::nullopt;
}

double WingMesh::total_area() const {
  double a = 0.0;
  for (const auto& tr : triangles) a += tri_area(vertices[tr[0]], vertices[tr[1]], vertices[tr[2]]);
  return a;
}

double WingMesh::span() const {
  double s = 0.0;
  for (const auto& v : vertices) s = std::max(s, v.norm());
  return s;
}

Wings build_wings(Species species, int triangle_count, double total_area_m2) {
  if (triangle_count < 4 || triangle_count % 2 != 0)
    throw std::invalid_argument("the wing triangle count must be even and at least 4");
  const bool monarch = species == Species::monarch;
  const Outline fore_full = monarch ? monarch_fore() : swallowtail_fore();
  const Outline hind_full = monarch ? monarch_hind() : swallowtail_hind();
  const int per_side = triangle_count / 2;
  const double af = polyline_fan_area(fore_full), ah = polyline_fan_area(hind_full);
  const int n_fore = std::clamp(static_cast<int>(std::lround(per_side * af / (af + ah))), 1, per_side - 1);
  // A coarse wing has a simpler outline; the scale comes from the outline actually meshed, so even
  // four triangles carry the species' whole area.
  const Outline fore = coarsen(fore_full, n_fore);
  const Outline hind = coarsen(hind_full, per_side - n_fore);
  const double a_fore = polyline_fan_area(fore);
  const double a_hind = polyline_fan_area(hind);
  // One side carries half the area; lengths scale with the square root.
  const double scale = std::sqrt(0.5 * total_area_m2 / (a_fore + a_hind));
  Wings w;
  w.fore = triangulate(fore, n_fore, scale);
  w.hind = triangulate(hind, per_side - n_fore, scale);
  // Roots on the thorax: fore-wing just ahead of the hind-wing, both slightly off the midline.
  w.fore_root = Vec3(0.08, 0.06, 0.02) * scale;
  w.hind_root = Vec3(-0.04, 0.06, 0.0) * scale;
  return w;
}

}  // namespace papilio::flight
