#include "papilio/flight/flock.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "papilio/flight/worker_pool.hpp"

namespace papilio::flight {

namespace {

// The constraint keeps a micron more than the minimum, which absorbs the rounding of a step (about
// 1e-16 m), so the distance a test measures never dips under min_separation_m itself.
constexpr double kMarginM = 1e-6;
// Cyclic projections onto a butterfly's half-spaces before the final scaling (below): enough for
// two or three contacts at once, which is all a flock ever has.
constexpr int kProjectionPasses = 4;
// The path's direction at a butterfly's place: the chord over the next 5 cm.
constexpr double kTangentStepM = 0.05;

std::int64_t cell_coordinate(double x, double cell_m) {
  const double q = std::floor(x / cell_m);
  // A position is always finite in flight; a non-finite one still gets a cell, not undefined behaviour.
  return std::isfinite(q) ? static_cast<std::int64_t>(std::clamp(q, -1e15, 1e15)) : 0;
}

// Teschner et al. (2003)'s three large primes, one an axis.
constexpr std::array<std::uint64_t, 3> kCellPrimes{73856093u, 19349663u, 83492791u};

// One axis' term of the hash: the terms are xored.
std::uint64_t cell_term(std::int64_t c, int axis) {
  return static_cast<std::uint64_t>(c) * kCellPrimes[static_cast<std::size_t>(axis)];
}
std::uint32_t fold_hash(std::uint64_t h) { return static_cast<std::uint32_t>(h ^ (h >> 32)); }

std::uint32_t cell_hash(const std::array<std::int64_t, 3>& c) {  // a Flock::Cell
  return fold_hash(cell_term(c[0], 0) ^ cell_term(c[1], 1) ^ cell_term(c[2], 2));
}

bool finite_positive(double x) { return std::isfinite(x) && x > 0.0; }
bool finite_non_negative(double x) { return std::isfinite(x) && x >= 0.0; }

void check_rules(const FlockingParams& r) {
  if (!finite_positive(r.min_separation_m)) throw std::invalid_argument("a flock's min_separation_m must be positive");
  if (!(std::isfinite(r.separation_range_m) && r.separation_range_m > r.min_separation_m))
    throw std::invalid_argument("a flock's separation_range_m must be more than its min_separation_m");
  if (!finite_non_negative(r.separation_mps2) || !finite_non_negative(r.neighbour_range_m) ||
      !finite_non_negative(r.alignment_per_s) || !finite_non_negative(r.cohesion_per_s2) ||
      !finite_non_negative(r.max_steering_mps2) || !finite_non_negative(r.place_per_s2) ||
      !finite_non_negative(r.place_max_mps2))
    throw std::invalid_argument("a flock's ranges and gains must be finite and not negative");
  if (!finite_positive(r.max_speed_mps)) throw std::invalid_argument("a flock's max_speed_mps must be positive");
}

// Reynolds' prioritised acceleration allocation: each request in turn takes what it asks for
// while the budget lasts; the one that exhausts it is cut to what is left, and the rest get nothing.
void allocate(Vec3& total, double& budget, const Vec3& request) {
  if (budget <= 0.0) return;
  const double m = request.norm();
  if (m == 0.0) return;
  if (m <= budget) {
    total += request;
    budget -= m;
  } else {
    total += request * (budget / m);
    budget = 0.0;
  }
}

}  // namespace

// One part's scratch: the neighbours of the butterfly being stepped, fixed-capacity.
struct Flock::Scratch {
  Scratch(int capacity, std::size_t buckets)
      : near(static_cast<std::size_t>(capacity)),
        dist(static_cast<std::size_t>(capacity)),
        normal(static_cast<std::size_t>(capacity)),
        hit(static_cast<std::size_t>(capacity)),
        stamp(buckets, 0) {}
  std::vector<int> near;     // the close neighbours (Flock::close_m_)
  std::vector<double> dist;  // their distances
  std::vector<Vec3> normal;  // unit vectors toward them
  int count = 0;
  std::vector<int> hit;              // the places in the grid of those within reach (each butterfly is in one)
  std::vector<std::uint64_t> stamp;  // per bucket: the query that last took it
  std::uint64_t query = 0;
};

// The separation guarantee, for one butterfly i against the neighbours in its scratch. For each
// neighbour j at distance d along unit n (from i to j), i keeps its approach d·n (its displacement
// toward j) within half the slack, s = max(0, (d - min) / 2), and j, stepping the same pair from
// the same buffer, keeps its own within the other half. Then d' >= (p_j' - p_i')·n = d - Δi·n + Δj·n
// >= d - 2s: never under the minimum (or, already at it, never closer). Standing still satisfies
// every such half-space, so after projections onto them (which keep sliding along a contact) a final
// scaling toward zero always satisfies them all. Only neighbours with s < |Δi| can bind, and all of
// those lie within the grid's reach because |Δi| is cut to reach_m_ first.
class Flock::Constraint final : public StepConstraint {
 public:
  Constraint(const Flock& flock, const Scratch& scratch, int i, std::uint64_t& cuts, std::uint64_t& contacts)
      : flock_(flock), scratch_(scratch), i_(i), cuts_(cuts), contacts_(contacts) {}

  Vec3 limit(const Vec3& from, const Vec3& wanted) const override {
    Vec3 d = wanted;
    const double reach = flock_.reach_m_;
    const double len = d.norm();
    double moved = len;
    if (len > reach) {
      d *= reach / len;
      moved = d.norm();
      ++cuts_;
    }
    const double min_m = flock_.rules_.min_separation_m + kMarginM;
    const Scratch& s = scratch_;
    bool bound = false;
    for (int pass = 0; pass < kProjectionPasses; ++pass) {
      bool changed = false;
      for (int k = 0; k < s.count; ++k) {
        const double slack = std::max(0.0, 0.5 * (s.dist[k] - min_m));
        if (slack >= moved) continue;  // cannot bind: |Δ·n| <= |Δ| <= moved
        const Vec3& n = s.normal[k];
        const double excess = d.dot(n) - slack;
        if (excess > 0.0) {
          d -= excess * n;
          changed = true;
        }
      }
      if (!changed) break;
      bound = true;
    }
    if (bound) {
      const auto& floor = flock_.models_[static_cast<std::size_t>(i_)].params().ground_z_m;
      if (floor && from.z() + d.z() < *floor) d.z() = std::min(0.0, *floor - from.z());
      double lambda = 1.0;
      for (int k = 0; k < s.count; ++k) {
        const double slack = std::max(0.0, 0.5 * (s.dist[k] - min_m));
        const double approach = d.dot(s.normal[k]);
        if (approach > slack) lambda = std::min(lambda, slack / approach);
      }
      if (lambda < 1.0) d *= lambda;
      ++contacts_;
    }
    return d;
  }

 private:
  const Flock& flock_;
  const Scratch& scratch_;
  int i_;
  std::uint64_t& cuts_;
  std::uint64_t& contacts_;
};

Flock::Flock(const FlockParams& params) : rules_(params.rules) {
  const int n = static_cast<int>(params.butterflies.size());
  if (n < 1 || n > kMaxButterflies) throw std::invalid_argument("a flock has 1 to 256 butterflies");
  check_rules(rules_);
  const FlightParams& room = params.room;
  if (!finite_positive(room.dt_s)) throw std::invalid_argument("a flock's step must be positive");

  const auto vortex = std::make_shared<const CurlNoise>(room.seed, room.vortex_scale_m, room.vortex_scroll_per_s);
  struct WingsKey {
    Species species;
    int triangles;
    double area;
    std::shared_ptr<const Wings> wings;
  };
  std::vector<WingsKey> wings;
  models_.reserve(static_cast<std::size_t>(n));
  for (FlightParams p : params.butterflies) {
    // Its own seed stays: it seeds only its restlessness. The room is everyone's.
    p.vortex_gain_n = room.vortex_gain_n;
    p.vortex_scale_m = room.vortex_scale_m;
    p.vortex_scroll_per_s = room.vortex_scroll_per_s;
    p.gravity_mps2 = room.gravity_mps2;
    p.wind_mps = room.wind_mps;
    p.air_density_kgpm3 = room.air_density_kgpm3;
    p.ground_z_m = room.ground_z_m;
    p.dt_s = room.dt_s;
    const double area = p.wing_area();
    auto it = std::find_if(wings.begin(), wings.end(), [&](const WingsKey& k) {
      return k.species == p.species && k.triangles == p.wing_triangles && k.area == area;
    });
    if (it == wings.end()) {
      wings.push_back({p.species, p.wing_triangles, area,
                       std::make_shared<const Wings>(build_wings(p.species, p.wing_triangles, area))});
      it = std::prev(wings.end());
    }
    models_.emplace_back(p, vortex, it->wings);
  }

  for (auto& k : kin_) k.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const FlightModel& m = models_[static_cast<std::size_t>(i)];
    kin_[0][static_cast<std::size_t>(i)] = {m.state().position_m, m.state().velocity_mps, m.path().progress_m()};
  }
  places_ = params.places.empty() ? std::vector<PathPlace>(static_cast<std::size_t>(n)) : params.places;
  if (static_cast<int>(places_.size()) != n) throw std::invalid_argument("a flock's places must be one per butterfly");
  for (int i = 0; i < n; ++i) {
    const PathPlace& pl = places_[static_cast<std::size_t>(i)];
    if (pl.leader == -1) continue;
    if (pl.leader < 0 || pl.leader >= n || pl.leader == i || !std::isfinite(pl.behind_m))
      throw std::invalid_argument("a place on a path follows another butterfly of the flock, a finite distance behind");
    if (!models_[static_cast<std::size_t>(i)].path().spline() ||
        !models_[static_cast<std::size_t>(pl.leader)].path().spline())
      throw std::invalid_argument("a place on a path needs both butterflies in path mode");
  }
  if (closest_pair_m() < rules_.min_separation_m)
    throw std::invalid_argument("two butterflies of a flock start closer than its min_separation_m");

  reach_m_ = rules_.max_speed_mps * room.dt_s;
  close_m_ = std::max(rules_.separation_range_m, rules_.min_separation_m + kMarginM + 2.0 * reach_m_);
  cell_m_ = std::max(rules_.neighbour_range_m, close_m_);
  std::uint32_t buckets = 64;
  while (buckets < 2u * static_cast<std::uint32_t>(n)) buckets *= 2;
  bucket_mask_ = buckets - 1;
  bucket_start_.assign(buckets + 1, 0);
  for (auto* g : {&grid_x_, &grid_y_, &grid_z_, &grid_vx_, &grid_vy_, &grid_vz_})
    g->assign(static_cast<std::size_t>(n), 0.0);
  grid_index_.assign(static_cast<std::size_t>(n), 0);
  cell_.assign(static_cast<std::size_t>(n), {0, 0, 0});
  bucket_.assign(static_cast<std::size_t>(n), 0);
  cuts_.assign(static_cast<std::size_t>(n), 0);
  contacts_.assign(static_cast<std::size_t>(n), 0);
  for (int part = 0; part < WorkerPool::kMaxThreads; ++part) scratch_.push_back(std::make_unique<Scratch>(n, buckets));
  selected_.reserve(static_cast<std::size_t>(n));
  by_distance_.reserve(static_cast<std::size_t>(n));
}

Flock::~Flock() = default;

std::uint64_t Flock::speed_cuts() const {
  std::uint64_t sum = 0;
  for (const std::uint64_t c : cuts_) sum += c;
  return sum;
}

std::uint64_t Flock::contacts() const {
  std::uint64_t sum = 0;
  for (const std::uint64_t c : contacts_) sum += c;
  return sum;
}

double Flock::closest_pair_m() const {
  double best = std::numeric_limits<double>::infinity();
  const auto& k = kin_[static_cast<std::size_t>(cur_)];
  for (std::size_t i = 0; i < k.size(); ++i)
    for (std::size_t j = i + 1; j < k.size(); ++j) best = std::min(best, (k[j].position - k[i].position).norm());
  return best;
}

void Flock::build_grid() {
  const auto& k = kin_[static_cast<std::size_t>(cur_)];
  const int n = size();
  std::fill(bucket_start_.begin(), bucket_start_.end(), 0);
  for (int i = 0; i < n; ++i) {
    const Vec3& p = k[static_cast<std::size_t>(i)].position;
    Cell& c = cell_[static_cast<std::size_t>(i)];
    c = {cell_coordinate(p.x(), cell_m_), cell_coordinate(p.y(), cell_m_), cell_coordinate(p.z(), cell_m_)};
    bucket_[static_cast<std::size_t>(i)] = cell_hash(c) & bucket_mask_;
    ++bucket_start_[bucket_[static_cast<std::size_t>(i)] + 1];
  }
  for (std::size_t b = 1; b < bucket_start_.size(); ++b) bucket_start_[b] += bucket_start_[b - 1];
  // Stable: by index within a bucket, so the order neighbours are summed in is always the same.
  // bucket_start_[b] runs ahead as bucket b fills and ends at b + 1's start; shifted back after.
  // Each entry carries its butterfly's position, so a query reads the arrays in order.
  for (int i = 0; i < n; ++i) {
    const std::size_t q = static_cast<std::size_t>(bucket_start_[bucket_[static_cast<std::size_t>(i)]]++);
    const Vec3& p = k[static_cast<std::size_t>(i)].position;
    grid_x_[q] = p.x();
    grid_y_[q] = p.y();
    grid_z_[q] = p.z();
    const Vec3& v = k[static_cast<std::size_t>(i)].velocity;
    grid_vx_[q] = v.x();
    grid_vy_[q] = v.y();
    grid_vz_[q] = v.z();
    grid_index_[q] = i;
  }
  for (std::size_t b = bucket_start_.size() - 1; b > 0; --b) bucket_start_[b] = bucket_start_[b - 1];
  bucket_start_[0] = 0;
}

void Flock::step_one(int i, Scratch& s) {
  const auto& before = kin_[static_cast<std::size_t>(cur_)];
  const Kinematics& me = before[static_cast<std::size_t>(i)];
  const Cell& my_cell = cell_[static_cast<std::size_t>(i)];
  const double cell2 = cell_m_ * cell_m_;

  // Every butterfly within the grid's reach, each once: the buckets of those of the 27 cells round
  // its own that come within the reach of it, each bucket once (two cells may hash to one: a stamp
  // per bucket says it was seen this query), every butterfly in them checked by distance (so one of
  // a far cell that shares a bucket is left out).
  std::array<std::uint32_t, 27> buckets;  // the first bucket_count are set; no need to clear the rest
  int bucket_count = 0;
  ++s.query;
  // Per axis and offset d = -1, 0, 1: the square of how far the point is from that neighbour
  // cell (the face of its own below or above it, or 0), and the neighbour's term of the hash.
  std::array<std::array<double, 3>, 3> gap2;         // every entry set below
  std::array<std::array<std::uint64_t, 3>, 3> term;  // every entry set below
  for (int a = 0; a < 3; ++a) {
    const auto ua = static_cast<std::size_t>(a);
    const double lo = me.position[a] - static_cast<double>(my_cell[ua]) * cell_m_;
    gap2[ua] = {lo * lo, 0.0, (cell_m_ - lo) * (cell_m_ - lo)};
    for (int d = -1; d <= 1; ++d) term[ua][static_cast<std::size_t>(d + 1)] = cell_term(my_cell[ua] + d, a);
  }
  for (std::size_t z = 0; z < 3; ++z)
    for (std::size_t y = 0; y < 3; ++y)
      for (std::size_t x = 0; x < 3; ++x) {
        if (gap2[0][x] + gap2[1][y] + gap2[2][z] >= cell2) continue;  // the whole cell is out of reach
        const std::uint32_t b = fold_hash(term[0][x] ^ term[1][y] ^ term[2][z]) & bucket_mask_;
        if (bucket_start_[b] == bucket_start_[b + 1] || s.stamp[b] == s.query) continue;
        s.stamp[b] = s.query;
        buckets[static_cast<std::size_t>(bucket_count++)] = b;
      }
  // Within the neighbourhood, a neighbour counts toward alignment and cohesion; within the
  // separation range or the constraint's (the close ones), its distance and direction are kept
  // for separation and the constraint. Only those need a square root.
  s.count = 0;
  Vec3 mean_velocity = Vec3::Zero();
  Vec3 centroid = Vec3::Zero();
  int seen = 0;
  const double near2 = rules_.neighbour_range_m * rules_.neighbour_range_m;
  const double close2 = close_m_ * close_m_;
  const double reach2 = std::max(near2, close2);
  const double px = me.position.x(), py = me.position.y(), pz = me.position.z();
  // First, without a branch (which a crowd mispredicts at every other candidate), the places in
  // the grid of those within reach, in bucket order and then grid order; then those alone, in
  // the same order, so every sum below is added up as it always was.
  int hits = 0;
  for (int k = 0; k < bucket_count; ++k) {
    const std::uint32_t b = buckets[static_cast<std::size_t>(k)];
    for (int q = bucket_start_[b]; q < bucket_start_[b + 1]; ++q) {
      const auto u = static_cast<std::size_t>(q);
      const double rx = grid_x_[u] - px, ry = grid_y_[u] - py, rz = grid_z_[u] - pz;
      const double d2 = rx * rx + ry * ry + rz * rz;
      s.hit[static_cast<std::size_t>(hits)] = q;
      hits += static_cast<int>((d2 < reach2) & (grid_index_[u] != i) & (d2 != 0.0));
    }
  }
  for (int h = 0; h < hits; ++h) {
    const auto u = static_cast<std::size_t>(s.hit[static_cast<std::size_t>(h)]);
    const double rx = grid_x_[u] - px, ry = grid_y_[u] - py, rz = grid_z_[u] - pz;
    const double d2 = rx * rx + ry * ry + rz * rz;
    if (d2 < near2) {
      mean_velocity += Vec3(grid_vx_[u], grid_vy_[u], grid_vz_[u]);
      centroid += Vec3(grid_x_[u], grid_y_[u], grid_z_[u]);
      ++seen;
    }
    if (d2 < close2) {
      const double d = std::sqrt(d2);
      const double inv = 1.0 / d;
      const auto slot = static_cast<std::size_t>(s.count++);
      s.near[slot] = grid_index_[u];
      s.dist[slot] = d;
      s.normal[slot] = Vec3(rx * inv, ry * inv, rz * inv);
    }
  }

  // Reynolds' three rules from the state before the step.
  Vec3 separation = Vec3::Zero();
  const double sep_span = rules_.separation_range_m - rules_.min_separation_m;
  for (int k = 0; k < s.count; ++k) {
    const double d = s.dist[static_cast<std::size_t>(k)];
    if (d < rules_.separation_range_m) {
      const double w = std::min(1.0, (rules_.separation_range_m - d) / sep_span);
      separation -= (rules_.separation_mps2 * w * w) * s.normal[static_cast<std::size_t>(k)];
    }
  }
  Vec3 steering = Vec3::Zero();
  double budget = rules_.max_steering_mps2;
  allocate(steering, budget, separation);
  const PathPlace& place = places_[static_cast<std::size_t>(i)];
  if (place.leader >= 0) allocate(steering, budget, place_steering(i, place));
  if (seen > 0) {
    const double inv = 1.0 / seen;
    allocate(steering, budget, rules_.alignment_per_s * (mean_velocity * inv - me.velocity));
    allocate(steering, budget, rules_.cohesion_per_s2 * (centroid * inv - me.position));
  }

  const Constraint constraint(*this, s, i, cuts_[static_cast<std::size_t>(i)], contacts_[static_cast<std::size_t>(i)]);
  FlightModel& m = models_[static_cast<std::size_t>(i)];
  m.step(FlockInput{steering, &constraint});
  kin_[static_cast<std::size_t>(cur_ ^ 1)][static_cast<std::size_t>(i)] = {m.state().position_m, m.state().velocity_mps,
                                                                           m.path().progress_m()};
}

Vec3 Flock::place_steering(int i, const PathPlace& place) const {
  const auto& before = kin_[static_cast<std::size_t>(cur_)];
  const FlightModel& m = models_[static_cast<std::size_t>(i)];
  // Progress is unwrapped (a loop's laps add its length), so the difference needs no wrapping.
  const double want = before[static_cast<std::size_t>(place.leader)].progress_m - place.behind_m;
  const double behind = want - before[static_cast<std::size_t>(i)].progress_m;
  const SampledSpline& curve = *m.path().spline();
  const double s = before[static_cast<std::size_t>(i)].progress_m;
  const Vec3 along = curve.point_at(s + kTangentStepM) - curve.point_at(s);
  const double len = along.norm();
  if (len == 0.0) return Vec3::Zero();  // the open end of a path: nowhere to go
  const double a = std::clamp(rules_.place_per_s2 * behind, -rules_.place_max_mps2, rules_.place_max_mps2);
  return (a / len) * along;
}

void Flock::step_part(int part, int parts) {
  const int n = size();
  const int begin = static_cast<int>(static_cast<long>(n) * part / parts);
  const int end = static_cast<int>(static_cast<long>(n) * (part + 1) / parts);
  Scratch& s = *scratch_[static_cast<std::size_t>(part)];
  for (int i = begin; i < end; ++i) step_one(i, s);
}

void Flock::step() {
  build_grid();
  step_part(0, 1);
  cur_ ^= 1;
  ++steps_;
}

void Flock::step(WorkerPool& pool) {
  build_grid();
  auto job = [this](int part, int parts) { step_part(part, parts); };
  pool.run(job);
  cur_ ^= 1;
  ++steps_;
}

std::span<const int> Flock::select(const Addressee& who) {
  selected_.clear();
  const int n = size();
  switch (who.kind) {
    case Addressee::Kind::one:
      if (who.index >= 0 && who.index < n) selected_.push_back(who.index);
      break;
    case Addressee::Kind::all:
      for (int i = 0; i < n; ++i) selected_.push_back(i);
      break;
    case Addressee::Kind::nearest: {
      by_distance_.clear();
      for (int i = 0; i < n; ++i)
        by_distance_.emplace_back((butterfly(i).state().position_m - who.point).squaredNorm(), i);
      const auto k = static_cast<std::ptrdiff_t>(std::clamp(who.count, 0, n));
      // Pairs order by distance, then index: the nearest first, ties to the lower index.
      std::partial_sort(by_distance_.begin(), by_distance_.begin() + k, by_distance_.end());
      for (std::ptrdiff_t q = 0; q < k; ++q) selected_.push_back(by_distance_[static_cast<std::size_t>(q)].second);
      break;
    }
  }
  return {selected_.data(), selected_.size()};
}

void Flock::react(const Addressee& who, const Reaction& what) {
  const std::span<const int> chosen = select(who);
  if (chosen.empty()) return;
  Vec3 away = Vec3::Zero();
  if (what.kind == Reaction::Kind::flee) {
    Vec3 centroid = Vec3::Zero();
    for (const int i : chosen) centroid += butterfly(i).state().position_m;
    away = centroid / static_cast<double>(chosen.size()) - what.from;
    away.z() = 0.0;
    // Right above or below the group there is no "away": it leaves along x.
    away = away.norm() < 1e-6 ? Vec3(Vec3::UnitX()) : Vec3(away.normalized());
  }
  for (const int i : chosen) {
    FlightModel& m = butterfly(i);
    switch (what.kind) {
      case Reaction::Kind::wake:
        m.clear_divert();
        m.set_manual_speed(std::nullopt);
        break;
      case Reaction::Kind::rest:
        m.divert(m.state().position_m, true);
        m.set_manual_speed(0.0);
        break;
      case Reaction::Kind::flee:
        m.divert(m.state().position_m + away * what.distance_m, false);
        m.set_manual_speed(std::nullopt);
        break;
    }
  }
}

PathParams offset_path(PathParams path, const Vec3& offset) {
  for (Vec3& k : path.keypoints) k += offset;
  for (Vec3& p : path.spline.points) p += offset;
  return path;
}

Vec3 point_along(const PathParams& path, double arc_m) {
  if (path.mode != TargetMode::path) throw std::invalid_argument("point_along needs a path-mode path");
  return SampledSpline(path.spline).point_at(arc_m);
}

}  // namespace papilio::flight
