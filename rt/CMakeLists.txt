# ilcan::rt — the real-time side: bus plan and budget (now), fixed-step loop, clocks, rings,
# supervisor, lifecycle (Real-time controller issue). Uses drivers, control, config.
file(GLOB ILCAN_RT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_rt STATIC ${ILCAN_RT_SOURCES})
add_library(ilcan::rt ALIAS ilcan_rt)
set_target_properties(ilcan_rt PROPERTIES EXPORT_NAME rt POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_rt PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(ilcan_rt PUBLIC ilcan::drivers ilcan::control ilcan::config
                      PRIVATE $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_rt EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
