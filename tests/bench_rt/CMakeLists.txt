# Benchmarks of the real-time controller (Google Benchmark), built with ILCAN_BUILD_BENCHMARKS:
# one Controller::cycle on a replay bus (p50/p99/max per cycle), the lockstep run of controller +
# virtual robot (real-time factor). They report, they never assert timings. And loop_latency,
# the wake-up latency of the 1 kHz loop (PeriodicTimer + MonotonicClock), for
# scripts/latency.sh to print beside cyclictest.
if(NOT ILCAN_BUILD_BENCHMARKS OR NOT TARGET ilcan::sim)
  return()
endif()
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(WARNING "ILCAN_BUILD_BENCHMARKS: Google Benchmark not found (libbenchmark-dev); "
                  "skipping tests/bench_rt")
  return()
endif()
add_executable(ilcan_rt_bench rt_bench.cpp)
target_include_directories(ilcan_rt_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../common)
target_link_libraries(ilcan_rt_bench PRIVATE ilcan::rt ilcan::sim benchmark::benchmark
                                             ilcan_warnings)
target_compile_definitions(ilcan_rt_bench PRIVATE
                           ILCAN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../..")

add_executable(ilcan_loop_latency loop_latency.cpp)
target_link_libraries(ilcan_loop_latency PRIVATE ilcan::rt ilcan_warnings)

# ilcan_soak: an hour (default) of simulated time in lockstep with a fault every few seconds,
# each recovered by a new run; reports stop causes, reaction times, allocations in the loop,
# memory growth and lost frames (scripts/soak.sh; not in CI). Counts allocations as
# tests/rt_alloc does (tests/common/alloc_counter.cpp replaces operator new and malloc).
add_executable(ilcan_soak soak.cpp ../common/alloc_counter.cpp)
target_include_directories(ilcan_soak PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../common)
target_link_libraries(ilcan_soak PRIVATE ilcan::rt ilcan::sim ilcan_warnings)
target_compile_definitions(ilcan_soak PRIVATE
                           ILCAN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../..")
