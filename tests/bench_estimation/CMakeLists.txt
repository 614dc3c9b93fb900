# Benchmarks of ilcan::estimation (Google Benchmark), built with ILCAN_BUILD_BENCHMARKS. They
# report, they never assert timings.
if(NOT ILCAN_BUILD_BENCHMARKS OR NOT TARGET ilcan::estimation)
  return()
endif()
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(WARNING "ILCAN_BUILD_BENCHMARKS: Google Benchmark not found (libbenchmark-dev); "
                  "skipping tests/bench_estimation")
  return()
endif()
add_executable(ilcan_estimation_bench estimation_bench.cpp)
target_link_libraries(ilcan_estimation_bench PRIVATE ilcan::estimation benchmark::benchmark
                      ilcan_warnings)
target_compile_definitions(ilcan_estimation_bench PRIVATE ILCAN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../..")
