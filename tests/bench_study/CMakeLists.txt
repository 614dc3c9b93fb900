# Benchmarks of ilcan::study (Google Benchmark), built with ILCAN_BUILD_BENCHMARKS. They report,
# they never assert timings.
if(NOT ILCAN_BUILD_BENCHMARKS OR NOT TARGET ilcan::study)
  return()
endif()
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(WARNING "ILCAN_BUILD_BENCHMARKS: Google Benchmark not found (libbenchmark-dev); "
                  "skipping tests/bench_study")
  return()
endif()
add_executable(ilcan_learn_bench learn_bench.cpp)
target_link_libraries(ilcan_learn_bench PRIVATE ilcan::study benchmark::benchmark ilcan_warnings)
target_compile_definitions(ilcan_learn_bench PRIVATE ILCAN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../..")
