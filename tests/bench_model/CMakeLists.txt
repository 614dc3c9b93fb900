# Benchmarks of ilcan::model (Google Benchmark), built with ILCAN_BUILD_BENCHMARKS. They report,
# they never assert timings. Self-contained so it does not depend on tests/bench's helpers.
if(NOT ILCAN_BUILD_BENCHMARKS OR NOT TARGET ilcan::model)
  return()
endif()
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(WARNING "ILCAN_BUILD_BENCHMARKS: Google Benchmark not found (libbenchmark-dev); "
                  "skipping tests/bench_model")
  return()
endif()
add_executable(ilcan_model_bench model_bench.cpp)
target_link_libraries(ilcan_model_bench PRIVATE ilcan::model benchmark::benchmark ilcan_warnings)
target_compile_definitions(ilcan_model_bench PRIVATE ILCAN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../..")
# ElasticPlant::step next to the model calls it is made of (the simulator's speed).
if(TARGET ilcan::sim)
  target_link_libraries(ilcan_model_bench PRIVATE ilcan::sim)
  target_compile_definitions(ilcan_model_bench PRIVATE ILCAN_BENCH_HAS_SIM=1)
endif()
