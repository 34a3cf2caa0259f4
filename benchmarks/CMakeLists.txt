add_executable(flight_bench flight_bench.cpp)
target_link_libraries(flight_bench PRIVATE papilio_flight benchmark::benchmark_main)

# The flock: 200 butterflies, coarse and full-mesh wings, on 1 and 2 threads (docs/model.md §7).
add_executable(flock_bench flock_bench.cpp)
target_link_libraries(flock_bench PRIVATE papilio_flight benchmark::benchmark)

add_executable(control_bench control_bench.cpp)
target_link_libraries(control_bench PRIVATE papilio_app benchmark::benchmark_main)
target_compile_definitions(control_bench PRIVATE PAPILIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Modbus TCP loopback: frames per second through ModbusServoBus next to a bare libmodbus loop.
add_executable(modbus_bench modbus_bench.cpp)
# Then the skew between six buses in one tick, through control::BusSkew (issue 18).
target_link_libraries(modbus_bench PRIVATE papilio_control papilio_modbus papilio_modbus_emulator benchmark::benchmark)

# The show-control inputs: a datagram's cost to decode and to handle, and a flood over loopback to a
# real ShowReceiver (packets a second absorbed) against the loop's take() from its mailbox.
add_executable(show_bench show_bench.cpp)
target_link_libraries(show_bench PRIVATE papilio_show benchmark::benchmark)

# Smoke runs of every benchmark (ctest label bench-smoke, part of make test): each program briefly
# and the latency script for 1 s, each passing only when it exits 0 and printed its figures
# (benchmarks/smoke.sh checks the lines), so a benchmark that breaks fails the suite instead of the next
# make bench. About a second each in Release. The asan and arm64 presets build no benchmarks
# (PAPILIO_BUILD_BENCH OFF); CMakePresets.json says why in each test preset.
if(PAPILIO_BUILD_TESTS)
  set(smoke ${CMAKE_CURRENT_SOURCE_DIR}/smoke.sh)
  # Debian 12's Google Benchmark is 1.7.1: --benchmark_min_time is a bare number of seconds (the
  # "0.01s" and "10x" forms came with 1.8). A cross build's programs run under its emulator.
  add_test(NAME bench-smoke.flight_bench COMMAND ${smoke} --benchmarks --
           ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:flight_bench> --benchmark_min_time=0.01)
  # The room's four (the crowd's differ only in where the butterflies start) and the pool's, and
  # the table of issue 18's figures after them: the room's four rows, wall and CPU each.
  set(x [[[0-9]+\.[0-9]+x]])
  add_test(NAME bench-smoke.flock_bench COMMAND ${smoke} --benchmarks
           --expect "^  room, 64 triangles +1 +${x} +${x} +${x} *$"
           --expect "^  room, 64 triangles +2 +${x} +${x} +${x} *$"
           --expect "^  room, 2096 triangles +1 +${x} +${x} +${x} *$"
           --expect "^  room, 2096 triangles +2 +${x} +${x} +${x} *$"
           -- ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:flock_bench> --benchmark_min_time=0.01
           --benchmark_filter=crowd:0|PoolRoundTrip)
  add_test(NAME bench-smoke.control_bench COMMAND ${smoke} --benchmarks --
           ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:control_bench> --benchmark_min_time=0.01)
  add_test(NAME bench-smoke.show_bench COMMAND ${smoke} --benchmarks --
           ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:show_bench> --benchmark_min_time=0.01)
  # By default its 4 Google Benchmark runs last 2 s each and its interleaved ratios take 10 rounds
  # of 0.3 s a stack, twice: 20 s in all. Here 0.05 s runs and 2 rounds of 0.05 s, and every summary
  # line it prints must be there.
  add_test(NAME bench-smoke.modbus_bench COMMAND ${smoke} --benchmarks
           --expect [[^  papilio +[0-9]+ frames/s +bare libmodbus +[0-9]+ frames/s +ratio [0-9.]+ +wire [0-9]+ bytes a tick]]
           --expect [[^  papilio\+fb +[0-9]+ frames/s +bare libmodbus +[0-9]+ frames/s +ratio [0-9.]+]]
           --expect [[^  interleaved, 2 rounds of 0.05 s each: papilio [0-9]+ frames/s, bare [0-9]+ frames/s, median ratio [0-9.]+$]]
           --expect [[^  interleaved, 2 rounds of 0.05 s each \(with feedback\): papilio [0-9]+ frames/s, bare [0-9]+ frames/s, median ratio [0-9.]+$]]
           --expect [[^  skew between 6 buses in one tick, 100 Hz for 0.3 s: p99 [0-9]+ µs \(p50 [0-9]+ µs, p99 [0-9]+ µs, max [0-9]+ µs over [0-9]+ ticks; ]]
           --expect [[^  RTU at 115200 baud 8E1, same frame: [0-9]+ bytes a tick, [0-9.]+ ms, [0-9.]+ frames/s \(computed\)$]]
           -- ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:modbus_bench>
           --benchmark_min_time=0.05 --rounds=2 --round_ms=50 --skew_ms=300)
  # cyclictest and papilio at SCHED_FIFO 80, 1 s each (needs root, as make bench does). Alone
  # (RUN_SERIAL): its real-time threads would pre-empt the timing-sensitive tests sharing a core.
  set(n [[[0-9]+(\.[0-9])?]])
  add_test(NAME bench-smoke.latency COMMAND ${smoke}
           --expect "^  cyclictest -m -t1 -p80 -i1000 +${n} +${n} +${n} +${n}$"
           --expect "^  papilio run --latency-test +${n} +${n} +${n} +${n} +\\([0-9]+ overruns\\)$"
           --expect [[^  ratio papilio / cyclictest +p99 [0-9]+\.[0-9]+, max [0-9]+\.[0-9]+$]]
           -- ${CMAKE_CURRENT_SOURCE_DIR}/latency_vs_cyclictest.sh 1 $<TARGET_FILE:papilio>)
  set_tests_properties(bench-smoke.latency PROPERTIES RUN_SERIAL TRUE)
  set_tests_properties(bench-smoke.flight_bench bench-smoke.flock_bench bench-smoke.control_bench bench-smoke.modbus_bench bench-smoke.show_bench
                       bench-smoke.latency PROPERTIES LABELS bench-smoke TIMEOUT 60)
endif()
