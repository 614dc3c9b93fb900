cmake_minimum_required(VERSION 3.25)
project(ilcan VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Drive-level controller and offline ILC for elastic-joint robots on CAN")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(ILCAN_BUILD_TESTS "Build the unit, integration and vcan tests" ON)
option(ILCAN_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(ILCAN_BUILD_APPS "Build the ilcan and ilcan-rt executables" ON)
option(ILCAN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ILCAN_TSAN "Build with ThreadSanitizer (for the lock-free rings)" OFF)
option(ILCAN_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

include(GNUInstallDirs)
include(cmake/Warnings.cmake)
include(cmake/Sanitizers.cmake)

add_subdirectory(io)
add_subdirectory(drivers)
add_subdirectory(config)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/control/CMakeLists.txt)
  add_subdirectory(control)
endif()
add_subdirectory(rt)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/model/CMakeLists.txt)
  add_subdirectory(model)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sim/CMakeLists.txt)
  add_subdirectory(sim)
endif()
foreach(offline estimation ilc identification)  # offline modules, added once they have sources
  file(GLOB _offline_sources ${CMAKE_CURRENT_SOURCE_DIR}/${offline}/src/*.cpp)
  if(_offline_sources)
    add_subdirectory(${offline})
  endif()
endforeach()
if(TARGET ilcan::sim AND TARGET ilcan::estimation AND TARGET ilcan::ilc)
  add_subdirectory(study)
endif()
if(ILCAN_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(ILCAN_BUILD_TESTS OR ILCAN_FUZZ OR ILCAN_BUILD_BENCHMARKS)
  enable_testing()
  add_subdirectory(tests)
endif()

# find_package(ilcan) for outside projects.
include(CMakePackageConfigHelpers)
install(EXPORT ilcanTargets NAMESPACE ilcan:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ilcan)
configure_package_config_file(cmake/ilcanConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/ilcanConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ilcan)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ilcanConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ilcanConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/ilcanConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ilcan)
