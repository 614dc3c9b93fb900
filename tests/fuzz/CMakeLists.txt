# libFuzzer targets, built with -DILCAN_FUZZ=ON and clang, e.g.
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DILCAN_FUZZ=ON
#   ninja -C build-fuzz ilcan_candump_fuzz && ctest --test-dir build-fuzz -L fuzz
# Each target compiles its own sanitized copy of the sources it fuzzes: the module libraries
# are built without the fuzzer instrumentation.
if(NOT ILCAN_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(WARNING "ILCAN_FUZZ needs clang (CXX=clang++), not ${CMAKE_CXX_COMPILER_ID}; "
                  "skipping tests/fuzz")
  return()
endif()

set(ILCAN_FUZZ_SANITIZERS -fsanitize=fuzzer,address,undefined)
set(ILCAN_FUZZ_SECONDS 20 CACHE STRING "How long each fuzz test of ctest runs [s]")

# ilcan_add_fuzzer(<name> SOURCES <files...> INCLUDES <dirs...> CORPUS <dir> [DICT <file>])
# adds the executable and a ctest test (label "fuzz") that runs it for ILCAN_FUZZ_SECONDS on a
# working corpus in the build tree, seeded from the corpus in the source tree (never written).
function(ilcan_add_fuzzer name)
  cmake_parse_arguments(F "" "CORPUS;DICT" "SOURCES;INCLUDES" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_include_directories(${name} PRIVATE ${F_INCLUDES})
  target_compile_features(${name} PRIVATE cxx_std_20)
  target_compile_options(${name} PRIVATE ${ILCAN_FUZZ_SANITIZERS} -fno-sanitize-recover=undefined
                                         -fno-omit-frame-pointer -g -O1)
  target_link_options(${name} PRIVATE ${ILCAN_FUZZ_SANITIZERS})
  target_link_libraries(${name} PRIVATE ilcan_warnings)
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus/${name})
  set(artifacts ${CMAKE_CURRENT_BINARY_DIR}/artifacts/${name}/)
  file(MAKE_DIRECTORY ${work} ${artifacts})
  set(dict_arg)
  if(F_DICT)
    set(dict_arg -dict=${F_DICT})
  endif()
  add_test(NAME ${name}
           COMMAND ${name} -max_total_time=${ILCAN_FUZZ_SECONDS} -max_len=4096 -timeout=10
                   -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix=${artifacts}
                   ${dict_arg} ${work} ${F_CORPUS})
  math(EXPR timeout "${ILCAN_FUZZ_SECONDS} * 3 + 60")
  set_tests_properties(${name} PROPERTIES LABELS "fuzz" TIMEOUT ${timeout})
endfunction()

file(GLOB ILCAN_CANDUMP_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/drivers/src/candump_*.cpp)
ilcan_add_fuzzer(ilcan_candump_fuzz
  SOURCES candump_fuzz.cpp ${ILCAN_CANDUMP_SOURCES}
  INCLUDES ${PROJECT_SOURCE_DIR}/drivers/include
  CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/candump
  DICT ${CMAKE_CURRENT_SOURCE_DIR}/candump.dict)
