# ilcan_rt_alloc_tests: proves that the real-time building blocks (PID, table player, SPSC ring,
# clocks and periodic timer, cycle telemetry) allocate nothing per cycle. A binary of its own
# because it replaces the global operator new/delete (as tests/drivers_alloc does).
if(NOT TARGET ilcan_test_main)
  return()
endif()
add_executable(ilcan_rt_alloc_tests rt_alloc_test.cpp ../common/alloc_counter.cpp)
target_link_libraries(ilcan_rt_alloc_tests PRIVATE ilcan_test_main ilcan::rt ilcan_warnings)
if(TARGET ilcan::sim)
  # The cyclic bus exchange with the CiA 402 master, against the emulated robot; the whole
  # controller cycle against the virtual robot (sim with physics).
  target_sources(ilcan_rt_alloc_tests PRIVATE bus_exchange_alloc_test.cpp
                                              controller_alloc_test.cpp runner_alloc_test.cpp)
  target_link_libraries(ilcan_rt_alloc_tests PRIVATE ilcan::sim)
  target_compile_definitions(ilcan_rt_alloc_tests PRIVATE ILCAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             ILCAN_BINARY_DIR="${PROJECT_BINARY_DIR}")
endif()
gtest_discover_tests(ilcan_rt_alloc_tests PROPERTIES LABELS "unit;rt;alloc"
                     DISCOVERY_TIMEOUT 60)

# ThreadSanitizer: in an ILCAN_TSAN=ON build, `ctest -L tsan` runs the SPSC ring tests of
# ilcan_rt_tests (tests/rt/spsc_ring_test.cpp: two threads, millions of items).
if(TARGET ilcan_rt_tests)
  add_test(NAME rt.spsc_ring.tsan COMMAND ilcan_rt_tests --gtest_filter=SpscRing.*)
  set_tests_properties(rt.spsc_ring.tsan PROPERTIES LABELS "tsan" TIMEOUT 600)
endif()
