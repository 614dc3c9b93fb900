# ilcan_drivers_alloc_tests: proves that the simulated bus and the bus-load model allocate
# nothing on the real-time path. A binary of its own because it replaces the global
# operator new/delete, which would count (and could clash with) every other test's allocations.
if(NOT TARGET ilcan_test_main)
  return()
endif()
add_executable(ilcan_drivers_alloc_tests sim_bus_alloc_test.cpp ../common/alloc_counter.cpp)
target_link_libraries(ilcan_drivers_alloc_tests PRIVATE ilcan_test_main ilcan::drivers
                      ilcan_warnings)
gtest_discover_tests(ilcan_drivers_alloc_tests PROPERTIES LABELS "unit;drivers;alloc"
                     DISCOVERY_TIMEOUT 60)
