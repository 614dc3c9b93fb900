# Tests mirror the modules. Every test binary links test_main (gtest + --seed/--count).
if(ILCAN_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_library(ilcan_test_main STATIC common/test_main.cpp)
  target_include_directories(ilcan_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
  target_link_libraries(ilcan_test_main PUBLIC GTest::gtest PRIVATE ilcan_warnings)

  # ilcan_add_test_dir(<module> <libs...>): one binary per module from tests/<module>/*.cpp.
  function(ilcan_add_test_dir module)
    file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
    add_executable(ilcan_${module}_tests ${srcs})
    target_link_libraries(ilcan_${module}_tests PRIVATE ilcan_test_main ${ARGN} ilcan_warnings)
    target_compile_definitions(ilcan_${module}_tests PRIVATE
      ILCAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ILCAN_BINARY_DIR="${PROJECT_BINARY_DIR}")
    gtest_discover_tests(ilcan_${module}_tests PROPERTIES LABELS "unit;${module}"
                         DISCOVERY_TIMEOUT 60)
  endfunction()

  ilcan_add_test_dir(drivers ilcan::drivers)
  ilcan_add_test_dir(config ilcan::config)
endif()

foreach(sub vcan fuzz bench install)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
