# Executables. `ilcan` is the offline tool and simulator; `ilcan-rt` (Real-time controller
# issue) will link drivers, rt, control and config only.
find_package(CLI11 REQUIRED)
file(GLOB ILCAN_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ilcan/*.cpp)
add_executable(ilcan ${ILCAN_APP_SOURCES})
target_link_libraries(ilcan PRIVATE ilcan::rt ilcan::drivers ilcan::config CLI11::CLI11 ilcan_warnings)
install(TARGETS ilcan RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
