# Benchmarks (Google Benchmark), built with ILCAN_BUILD_BENCHMARKS. They report, they never
# assert timings; scripts/bench-*.sh put them side by side with other tools.
if(NOT ILCAN_BUILD_BENCHMARKS)
  return()
endif()
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(WARNING "ILCAN_BUILD_BENCHMARKS: Google Benchmark not found (libbenchmark-dev); "
                  "skipping tests/bench")
  return()
endif()

# ilcan_add_bench(<name> <sources...> LIBS <libs...>)
function(ilcan_add_bench name)
  cmake_parse_arguments(B "" "" "LIBS" ${ARGN})
  add_executable(${name} ${B_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark ilcan_warnings)
endfunction()

# candump reader/writer; also `--read FILE` for scripts/bench-reader.sh.
ilcan_add_bench(ilcan_candump_bench candump_bench.cpp LIBS ilcan::drivers)
