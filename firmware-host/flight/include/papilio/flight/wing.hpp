#pragma once
// Procedurally generated butterfly wings (docs/model.md §1): a planform outline per species, triangulated
// to a chosen count and scaled so the four wings add up to the species' area.
#include <Eigen/Core>

#include <array>
#include <optional>
#include <string_view>
#include <vector>

#include "papilio/flight/units.hpp"

namespace papilio::flight {

enum class Species { monarch, swallowtail };

/// Published body data of a species (docs/model.md §1).
struct SpeciesInfo {
  std::string_view name;
  double wing_area_m2;  ///< total over all four wings
  double mass_kg;
  int paper_triangles;  ///< triangle count of the paper's mesh, for comparison
};

/// The species' data.
const SpeciesInfo& species_info(Species s);
/// Parses "monarch" or "swallowtail".
std::optional<Species> species_from_name(std::string_view name);

/// One flat wing in its own frame: root at the origin, x toward the leading edge, y along the
/// span (outward for a left wing), z the normal. Right wings are mirror images (y → -y).
struct WingMesh {
  std::vector<Eigen::Vector2d> vertices;
  std::vector<std::array<int, 3>> triangles;
  // Structure of arrays for the aerodynamic kernel: centroid and area per triangle.
  std::vector<float> cx, cy, area;

  /// Sum of the triangle areas, m².
  double total_area() const;
  /// Largest distance of a vertex from the root, m.
  double span() const;
  std::size_t size() const { return triangles.size(); }
};

/// The left fore-wing and hind-wing and where their roots sit on the thorax (body frame, m).
struct Wings {
  WingMesh fore;
  WingMesh hind;
  Vec3 fore_root{0, 0, 0};
  Vec3 hind_root{0, 0, 0};

  /// Triangles over all four wings.
  int triangle_count() const { return 2 * static_cast<int>(fore.size() + hind.size()); }
  /// Area over all four wings, m².
  double total_area() const { return 2.0 * (fore.total_area() + hind.total_area()); }
};

/// Builds the wings of `species` with `triangle_count` triangles over all four wings (even, >= 4),
/// scaled to `total_area_m2` (all four wings). Deterministic.
Wings build_wings(Species species, int triangle_count, double total_area_m2);

}  // namespace papilio::flight
