# libFuzzer targets, built with -DILCAN_FUZZ=ON and clang, e.g.
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DILCAN_FUZZ=ON
#   ninja -C build-fuzz ilcan_fuzzers && ctest --test-dir build-fuzz -L fuzz
# The module libraries are instrumented too (cmake/Sanitizers.cmake), and each harness links
# the real ones: what is fuzzed is what ships.
if(NOT ILCAN_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(WARNING "ILCAN_FUZZ needs clang (CXX=clang++), not ${CMAKE_CXX_COMPILER_ID}; "
                  "skipping tests/fuzz")
  return()
endif()

set(ILCAN_FUZZ_SECONDS 30 CACHE STRING "How long each fuzz test of ctest runs [s]")
add_custom_target(ilcan_fuzzers)

# ilcan_add_fuzzer(<name> SOURCES <files...> LIBS <targets...> CORPUS <dir> [DICT <file>])
# adds the executable and a ctest test (label "fuzz") that runs it for ILCAN_FUZZ_SECONDS on a
# working corpus in the build tree, seeded from the corpus in the source tree (never written).
function(ilcan_add_fuzzer name)
  cmake_parse_arguments(F "" "CORPUS;DICT" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  add_dependencies(ilcan_fuzzers ${name})
  target_compile_features(${name} PRIVATE cxx_std_20)
  target_compile_definitions(${name} PRIVATE ILCAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE ${F_LIBS} ilcan::drivers ilcan::config ilcan_warnings)
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus/${name})
  set(artifacts ${CMAKE_CURRENT_BINARY_DIR}/artifacts/${name}/)
  file(MAKE_DIRECTORY ${work} ${artifacts})
  set(dict_arg)
  if(F_DICT)
    set(dict_arg -dict=${F_DICT})
  endif()
  add_test(NAME ${name}
           COMMAND ${name} -max_total_time=${ILCAN_FUZZ_SECONDS} -max_len=8192 -timeout=10
                   -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix=${artifacts}
                   ${dict_arg} ${work} ${F_CORPUS})
  math(EXPR timeout "${ILCAN_FUZZ_SECONDS} * 3 + 60")
  set_tests_properties(${name} PROPERTIES LABELS "fuzz" TIMEOUT ${timeout})
endfunction()

set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
ilcan_add_fuzzer(ilcan_candump_fuzz SOURCES candump_fuzz.cpp LIBS ilcan::drivers
  CORPUS ${corpus}/candump DICT ${CMAKE_CURRENT_SOURCE_DIR}/candump.dict)
# Issue 20: the Vector ASC and PEAK TRC readers (first byte: which one).
ilcan_add_fuzzer(ilcan_trace_text_fuzz SOURCES trace_text_fuzz.cpp LIBS ilcan::drivers
  CORPUS ${corpus}/trace_text)
# What the trace commands compute over a parsed trace whose timestamps go back or jump (the
# reader's time_steps, trace stats, trace report's bus-load windows).
ilcan_add_fuzzer(ilcan_trace_analysis_fuzz SOURCES trace_analysis_fuzz.cpp LIBS ilcan::drivers
  CORPUS ${corpus}/trace_analysis DICT ${CMAKE_CURRENT_SOURCE_DIR}/candump.dict)
# trace report's analysis (drivers::TraceReportBuilder) with config/default.yaml's directory:
# its counts, percentiles and histogram against recounts, one batch against two.
ilcan_add_fuzzer(ilcan_trace_report_fuzz SOURCES trace_report_fuzz.cpp LIBS ilcan::rt
  CORPUS ${corpus}/trace_report DICT ${CMAKE_CURRENT_SOURCE_DIR}/candump.dict)
ilcan_add_fuzzer(ilcan_sdo_client_fuzz SOURCES sdo_client_fuzz.cpp LIBS ilcan::drivers
  CORPUS ${corpus}/sdo_client)
ilcan_add_fuzzer(ilcan_robot_config_fuzz SOURCES robot_config_fuzz.cpp LIBS ilcan::config ilcan::rt
  CORPUS ${corpus}/robot_config DICT ${CMAKE_CURRENT_SOURCE_DIR}/yaml.dict)
ilcan_add_fuzzer(ilcan_tables_fuzz SOURCES tables_fuzz.cpp LIBS ilcan::control
  CORPUS ${corpus}/tables)
ilcan_add_fuzzer(ilcan_bus_exchange_fuzz SOURCES bus_exchange_fuzz.cpp LIBS ilcan::rt
  CORPUS ${corpus}/bus_exchange)
if(TARGET ilcan::ilc)
  ilcan_add_fuzzer(ilcan_learn_state_fuzz SOURCES learn_state_fuzz.cpp LIBS ilcan::ilc
    CORPUS ${corpus}/learn_state DICT ${CMAKE_CURRENT_SOURCE_DIR}/yaml.dict)
endif()
if(TARGET ilcan::sim)
  ilcan_add_fuzzer(ilcan_tracker_csv_fuzz SOURCES tracker_csv_fuzz.cpp LIBS ilcan::sim
    CORPUS ${corpus}/tracker_csv)
endif()
if(TARGET ilcan::estimation)
  ilcan_add_fuzzer(ilcan_decode_trace_fuzz SOURCES decode_trace_fuzz.cpp LIBS ilcan::estimation
    CORPUS ${corpus}/decode_trace DICT ${CMAKE_CURRENT_SOURCE_DIR}/candump.dict)
endif()
