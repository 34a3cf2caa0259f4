// Unit tests of the procedural wings (docs/model.md §1).
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "papilio/flight/wing.hpp"

namespace papilio::flight {
namespace {

double tri_area(const WingMesh& m, std::size_t t) {
  const auto& tr = m.triangles[t];
  const Eigen::Vector2d u = m.vertices[tr[1]] - m.vertices[tr[0]];
  const Eigen::Vector2d v = m.vertices[tr[2]] - m.vertices[tr[0]];
  return 0.5 * std::abs(u.x() * v.y() - u.y() * v.x());
}

// docs/model.md §1: wing area over all four wings, body mass, and the paper's triangle counts.
TEST(SpeciesInfo, MatchesThePublishedBodyData) {
  const SpeciesInfo& m = species_info(Species::monarch);
  EXPECT_EQ(m.name, "monarch");
  EXPECT_DOUBLE_EQ(m.wing_area_m2, 26e-4);
  EXPECT_DOUBLE_EQ(m.mass_kg, 0.428e-3);
  EXPECT_EQ(m.paper_triangles, 2096);
  const SpeciesInfo& s = species_info(Species::swallowtail);
  EXPECT_EQ(s.name, "swallowtail");
  EXPECT_DOUBLE_EQ(s.wing_area_m2, 28e-4);
  EXPECT_DOUBLE_EQ(s.mass_kg, 0.34e-3);
  EXPECT_EQ(s.paper_triangles, 4132);
  EXPECT_EQ(species_from_name("monarch"), Species::monarch);
  EXPECT_EQ(species_from_name("swallowtail"), Species::swallowtail);
  EXPECT_FALSE(species_from_name("Monarch").has_value());
}

TEST(BuildWings, HasExactlyTheRequestedTriangleCount) {
  for (Species sp : {Species::monarch, Species::swallowtail}) {
    for (int n : {4, 6, 16, 64, 100, 2096, 4132}) {
      const Wings w = build_wings(sp, n, species_info(sp).wing_area_m2);
      EXPECT_EQ(w.triangle_count(), n) << n;
      EXPECT_EQ(2 * (w.fore.size() + w.hind.size()), static_cast<std::size_t>(n));
      EXPECT_GE(w.fore.size(), 1u);
      EXPECT_GE(w.hind.size(), 1u);
    }
  }
}

TEST(BuildWings, RejectsOddOrTooSmallCounts) {
  for (int n : {2095, 4131, 5, 3, 2, 1, 0, -4})
    EXPECT_THROW(build_wings(Species::monarch, n, 26e-4), std::invalid_argument) << n;
}

TEST(BuildWings, FourWingsAddUpToTheSpeciesArea) {
  for (Species sp : {Species::monarch, Species::swallowtail}) {
    const double want = species_info(sp).wing_area_m2;
    for (int n : {48, 64, 100, 1000, 2096, 4132}) {
      const Wings w = build_wings(sp, n, want);
      EXPECT_NEAR(w.total_area(), want, 1e-9 * want) << n;
      EXPECT_NEAR(2.0 * (w.fore.total_area() + w.hind.total_area()), want, 1e-9 * want);
    }
  }
  // Any requested area, not just the species'.
  EXPECT_NEAR(build_wings(Species::monarch, 2096, 1e-3).total_area(), 1e-3, 1e-12);
}

// KNOWN LIBRARY BUG (reported, not fixed here): below 48 triangles the outline is coarsened but
// the scale still comes from the full outline, so the area comes out short: 4 triangles give 1.2%
// of the species' area, 16 give 78%, 40 give 98%. Run with --gtest_also_run_disabled_tests.
TEST(BuildWings, SmallCountsStillAddUpToTheSpeciesArea) {
  for (Species sp : {Species::monarch, Species::swallowtail}) {
    const double want = species_info(sp).wing_area_m2;
    for (int n : {4, 16, 40}) EXPECT_NEAR(build_wings(sp, n, want).total_area(), want, 1e-9 * want) << n;
  }
}

TEST(BuildWings, EveryTriangleHasPositiveArea) {
  for (Species sp : {Species::monarch, Species::swallowtail}) {
    for (int n : {4, 16, 2096, 4132}) {
      const Wings w = build_wings(sp, n, species_info(sp).wing_area_m2);
      for (const WingMesh* m : {&w.fore, &w.hind}) {
        for (std::size_t t = 0; t < m->size(); ++t) {
          EXPECT_GT(tri_area(*m, t), 0.0) << n << " triangle " << t;
          EXPECT_GT(m->area[t], 0.0f);
        }
      }
    }
  }
}

TEST(BuildWings, StructureOfArraysMatchesTheTriangles) {
  const Wings w = build_wings(Species::monarch, 2096, 26e-4);
  for (const WingMesh* m : {&w.fore, &w.hind}) {
    ASSERT_EQ(m->cx.size(), m->size());
    ASSERT_EQ(m->cy.size(), m->size());
    ASSERT_EQ(m->area.size(), m->size());
    double soa_area = 0.0;
    for (std::size_t t = 0; t < m->size(); ++t) {
      const auto& tr = m->triangles[t];
      for (int c : tr) {
        ASSERT_GE(c, 0);
        ASSERT_LT(static_cast<std::size_t>(c), m->vertices.size());
      }
      const Eigen::Vector2d c = (m->vertices[tr[0]] + m->vertices[tr[1]] + m->vertices[tr[2]]) / 3.0;
      EXPECT_NEAR(m->cx[t], c.x(), 1e-7 * m->span());
      EXPECT_NEAR(m->cy[t], c.y(), 1e-7 * m->span());
      EXPECT_NEAR(m->area[t], tri_area(*m, t), 1e-6 * tri_area(*m, t));
      soa_area += m->area[t];
    }
    EXPECT_NEAR(soa_area, m->total_area(), 1e-6 * m->total_area());
  }
}

TEST(BuildWings, LeftWingsSpanOutwardAlongPlusY) {
  const Wings w = build_wings(Species::monarch, 2096, 26e-4);
  for (const WingMesh* m : {&w.fore, &w.hind}) {
    double max_y = 0.0;
    for (const auto& v : m->vertices) {
      EXPECT_GE(v.y(), -1e-12);
      max_y = std::max(max_y, v.y());
    }
    EXPECT_GT(max_y, 0.5 * m->span());
    EXPECT_EQ(m->vertices[0], Eigen::Vector2d(0, 0));  // the root
  }
  // The fore-wing is the longer one, and both roots sit on the left of the thorax.
  EXPECT_GT(w.fore.span(), w.hind.span());
  EXPECT_GT(w.fore_root.y(), 0.0);
  EXPECT_GT(w.hind_root.y(), 0.0);
  EXPECT_GT(w.fore_root.x(), w.hind_root.x());
  // A monarch's fore-wing is some 4-6 cm from root to tip.
  EXPECT_GT(w.fore.span(), 0.03);
  EXPECT_LT(w.fore.span(), 0.07);
}

TEST(BuildWings, IsDeterministic) {
  for (Species sp : {Species::monarch, Species::swallowtail}) {
    const Wings a = build_wings(sp, 2096, 26e-4), b = build_wings(sp, 2096, 26e-4);
    for (auto [ma, mb] : {std::pair{&a.fore, &b.fore}, std::pair{&a.hind, &b.hind}}) {
      ASSERT_EQ(ma->vertices.size(), mb->vertices.size());
      for (std::size_t i = 0; i < ma->vertices.size(); ++i) ASSERT_EQ(ma->vertices[i], mb->vertices[i]);
      ASSERT_EQ(ma->triangles, mb->triangles);
      ASSERT_EQ(ma->cx, mb->cx);
      ASSERT_EQ(ma->cy, mb->cy);
      ASSERT_EQ(ma->area, mb->area);
    }
    EXPECT_EQ(a.fore_root, b.fore_root);
    EXPECT_EQ(a.hind_root, b.hind_root);
  }
}

TEST(BuildWings, SplitsTrianglesBetweenForeAndHindByArea) {
  const Wings w = build_wings(Species::monarch, 2096, 26e-4);
  const double share_tris = static_cast<double>(w.fore.size()) / (w.fore.size() + w.hind.size());
  const double share_area = w.fore.total_area() / (w.fore.total_area() + w.hind.total_area());
  EXPECT_NEAR(share_tris, share_area, 1.0 / 1048);
}

}  // namespace
}  // namespace papilio::flight
