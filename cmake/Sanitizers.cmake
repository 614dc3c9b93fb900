# Sanitizer builds apply to every target of the tree.
# ASan + UBSan with line tables only (-g1, after the build type's -g): the reports still name
# file:line, and the build compiles in about 60 % of the CPU time of -O2 -g
# (kinematic_kalman.cpp 52.7 -> 32.4 s, objects 4.7x smaller), the largest cost of scripts/
# test.sh. The optimisation stays the build type's -O2: at -O1 (ASan's documented choice) the
# build was another quarter faster but the Eigen-heavy tests ran twice as long
# (Em.RecoversKnownQAndRFromLongData 390 s against 186 s), which ate the gain.
if(ILCAN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
                      -g1)
  add_link_options(-fsanitize=address,undefined)
endif()
if(ILCAN_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -g1)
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
