# Sanitizer builds apply to every target of the tree.
# ASan + UBSan at -O1 with line tables (-g1), whatever the build type's -O and -g: -O1 is what
# ASan's documentation recommends, and the reports still name file:line. Against -O2 -g it
# compiles in about half the time (kinematic_kalman.cpp 52.7 → 24.6 s of CPU, objects 4.7×
# smaller), the largest single cost of scripts/test.sh.
if(ILCAN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
                      -O1 -g1)
  add_link_options(-fsanitize=address,undefined)
endif()
if(ILCAN_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
# The fuzz build instruments every module library for libFuzzer's coverage and with ASan and
# UBSan, so the fuzzers see into the code they drive (not only their harness); only the
# harnesses link the fuzzer's main (tests/fuzz). Line tables only, not full debug info: the
# sanitizers' reports still name file:line, and the build (unit tests, apps and fuzzers, scripts/
# test.sh) compiles ≈ 22 % faster (kinematic_kalman.cpp: 25.6 → 19.9 s) with objects 6.5× smaller.
if(ILCAN_FUZZ AND CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -gline-tables-only)
  add_link_options(-fsanitize=address,undefined)
endif()
