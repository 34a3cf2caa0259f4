// Benchmarks of the flock (docs/model.md §7): simulated seconds per wall-clock second of 200
// butterflies at 1 ms steps, with coarse 64-triangle wings and with the full 2,096-triangle
// monarch, on 1 and 2 worker threads (the caller's included). Issue 18's targets: 200 coarse at
// 5x real time or more on one thread, 200 full-mesh in real time on two.
//
// Besides Google Benchmark's lines it prints those figures in a table, the median (and range) of
// the runs (--benchmark_repetitions=N), each by the wall clock and by CPU time: this is often
// measured on a shared machine, where the wall clock says what the flock got of it and the CPU
// time what a core of its own would give.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "papilio/flight/flock.hpp"
#include "papilio/flight/worker_pool.hpp"

namespace {

using namespace papilio::flight;

const PathParams kBed{{{0, 0, 1.5}, {2, -0.5, 1.6}, {4, 0, 1.5}, {4, 3, 1.6}, {2, 3.5, 1.5}, {0, 3, 1.4}}, 0.5, true};

// The crowd: 200 butterflies on a 10 x 5 x 4 lattice 0.5 m apart, all flying lanes of one loop
// round a 4 m x 3 m bed, each from a keypoint of its own: every one has most of the flock within
// the neighbour grid's reach, the neighbour search's worst case.
FlockParams crowd(int triangles) {
  FlockParams f;
  for (int i = 0; i < 200; ++i) {
    FlightParams p;
    p.wing_triangles = triangles;
    p.seed = 1000 + static_cast<std::uint64_t>(i);
    const int row = (i / 10) % 5, layer = i / 50;
    p.start_position_m = Vec3(0.5 * (i % 10), 0.5 * row, 0.8 + 0.5 * layer);
    p.path = offset_path(kBed, Vec3(0.0, 0.0, 0.15 * (i % 8) - 0.5));
    p.path.first_keypoint = i % 6;
    f.butterflies.push_back(p);
  }
  return f;
}

// A room: eight groups of 25, each round a bed of its own in a 4 x 2 grid of beds 5 m apart
// (a 19 m x 8.5 m room), each group on a 5 x 5 lattice 0.4 m apart: an installation's density.
FlockParams room(int triangles) {
  FlockParams f;
  for (int i = 0; i < 200; ++i) {
    const int g = i / 25, k = i % 25, bed_row = g / 4, row = k / 5;
    const Vec3 bed(5.0 * (g % 4), 5.0 * bed_row, 0.0);
    FlightParams p;
    p.wing_triangles = triangles;
    p.seed = 1000 + static_cast<std::uint64_t>(i);
    p.start_position_m = bed + Vec3(0.4 * (k % 5), 0.4 * row, 1.5);
    p.path = offset_path(kBed, bed + Vec3(0.0, 0.0, 0.1 * (k % 5) - 0.2));
    p.path.first_keypoint = k % 6;
    f.butterflies.push_back(p);
  }
  return f;
}

double cpu_seconds(clockid_t clock) {
  timespec t{};
  clock_gettime(clock, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Args: wing triangles (all four wings), threads, layout (0: the room, 1: the crowd). One
// iteration is 0.1 simulated second (100 steps). Its figures, each simulated seconds per second:
// sim_s_per_wall_s by the wall clock (issue 18's figure); sim_s_per_cpu_s by the CPU time of the
// calling thread, which steps part 0 (what a core of its own gives: with 2 threads its time
// includes its wait for the other part, so that figure is if anything low); sim_s_per_cpu_s_all
// by the CPU time of every thread of the process (the flock's whole cost).
void BM_Flock200(benchmark::State& state) {
  const int triangles = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  Flock flock(state.range(2) == 0 ? room(triangles) : crowd(triangles));
  WorkerPool pool(threads);
  for (int k = 0; k < 50; ++k) flock.step(pool);  // past the first steps
  constexpr int kSteps = 100;
  const double dt = flock.butterfly(0).params().dt_s;
  const auto wall0 = std::chrono::steady_clock::now();
  const double cpu0 = cpu_seconds(CLOCK_THREAD_CPUTIME_ID), all0 = cpu_seconds(CLOCK_PROCESS_CPUTIME_ID);
  for (auto _ : state) {
    for (int k = 0; k < kSteps; ++k) flock.step(pool);
    benchmark::DoNotOptimize(flock.butterfly(0).state().position_m);
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const double cpu = cpu_seconds(CLOCK_THREAD_CPUTIME_ID) - cpu0, all = cpu_seconds(CLOCK_PROCESS_CPUTIME_ID) - all0;
  const double simulated = static_cast<double>(state.iterations()) * kSteps * dt;
  state.counters["sim_s_per_wall_s"] = simulated / wall;
  state.counters["sim_s_per_cpu_s"] = simulated / cpu;
  state.counters["sim_s_per_cpu_s_all"] = simulated / all;
  state.counters["contacts"] = static_cast<double>(flock.contacts());
}
BENCHMARK(BM_Flock200)
    ->ArgNames({"triangles", "threads", "crowd"})
    ->ArgsProduct({{64, 2096}, {1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// One fork and join of an empty job: what the pool adds to every step.
void BM_PoolRoundTrip(benchmark::State& state) {
  WorkerPool pool(static_cast<int>(state.range(0)));
  auto job = [](int, int) {};
  for (auto _ : state) pool.run(job);
}
BENCHMARK(BM_PoolRoundTrip)->Arg(1)->Arg(2)->UseRealTime();

// Google Benchmark's console lines, and each BM_Flock200 run's figures kept for the table.
class FlockReporter : public benchmark::ConsoleReporter {
 public:
  using ConsoleReporter::ConsoleReporter;
  struct Key {
    int triangles, threads, crowd;
    bool operator<(const Key& o) const {
      return std::tie(triangles, crowd, threads) < std::tie(o.triangles, o.crowd, o.threads);
    }
  };
  struct Runs {
    std::vector<double> wall, cpu, cpu_all;
  };

  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      // Every run, or (--benchmark_display_aggregates_only, --benchmark_report_aggregates_only)
      // only the medians.
      const bool median = r.run_type == Run::RT_Aggregate && r.aggregate_name == "median";
      if ((r.run_type != Run::RT_Iteration && !median) || r.error_occurred) continue;
      Key k{};
      if (std::sscanf(r.run_name.args.c_str(), "triangles:%d/threads:%d/crowd:%d", &k.triangles, &k.threads,
                      &k.crowd) != 3)
        continue;
      Runs& into = median ? medians_[k] : runs_[k];
      into.wall.push_back(r.counters.at("sim_s_per_wall_s").value);
      into.cpu.push_back(r.counters.at("sim_s_per_cpu_s").value);
      into.cpu_all.push_back(r.counters.at("sim_s_per_cpu_s_all").value);
    }
  }
  /// Each run's figures, or the medians alone when only those were reported.
  const std::map<Key, Runs>& runs() const { return runs_.empty() ? medians_ : runs_; }
  bool medians_only() const { return runs_.empty() && !medians_.empty(); }

 private:
  std::map<Key, Runs> runs_, medians_;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// "5.62x" alone, or "5.62x (5.40-5.71)" over several runs.
std::string figure(const std::vector<double>& v) {
  char out[64];
  if (v.size() == 1) {
    std::snprintf(out, sizeof out, "%.2fx", v[0]);
  } else {
    const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
    std::snprintf(out, sizeof out, "%.2fx (%.2f-%.2f)", median(v), *lo, *hi);
  }
  return out;
}

void print_table(const FlockReporter& reporter) {
  const auto& all = reporter.runs();
  if (all.empty()) return;
  std::size_t reps = 0;
  for (const auto& [key, runs] : all) reps = std::max(reps, runs.wall.size());
  std::printf("\nIssue 18's figures: flock step of 200 butterflies at 1 ms steps, simulated seconds per second%s\n",
              reporter.medians_only() ? ", median of the runs"
              : reps > 1              ? ", median (range) of the runs"
                                      : "");
  std::printf("(wall: by the wall clock; CPU: by the CPU time of the thread stepping part 0, a core of its own;\n"
              " CPU all: by the CPU time of all the flock's threads)\n");
  std::printf("  %-34s %-8s %-22s %-22s %-22s\n", "butterflies", "threads", "wall", "CPU", "CPU all");
  for (const auto& [key, runs] : all) {
    char what[64];
    std::snprintf(what, sizeof what, "%s, %d triangles", key.crowd ? "crowd (worst case)" : "room", key.triangles);
    std::printf("  %-34s %-8d %-22s %-22s %-22s\n", what, key.threads, figure(runs.wall).c_str(),
                figure(runs.cpu).c_str(), figure(runs.cpu_all).c_str());
  }
  std::printf("Targets (the room): 64 triangles >= 5x on 1 thread; 2,096 triangles >= 1x on 2 threads.\n");
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  // Colours only on a terminal: smoke.sh reads the lines from a pipe.
  FlockReporter reporter(isatty(STDOUT_FILENO) != 0 ? FlockReporter::OO_ColorTabular : FlockReporter::OO_Tabular);
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  print_table(reporter);
  std::fflush(stdout);
  return 0;
}
