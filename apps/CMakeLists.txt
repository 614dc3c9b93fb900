# Executables. `ilcan` is the offline tool and simulator; `ilcan-rt` (Real-time controller
# issue) will link drivers, rt, control and config only.
find_package(CLI11 REQUIRED)
file(GLOB ILCAN_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ilcan/*.cpp)
add_executable(ilcan ${ILCAN_APP_SOURCES})
target_link_libraries(ilcan PRIVATE ilcan::study ilcan::identification ilcan::rt ilcan::drivers
                      ilcan::io ilcan::config CLI11::CLI11 ilcan_warnings)
install(TARGETS ilcan RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET ilcan::sim)
  # ilcan sim: the virtual robot on SocketCAN (apps/ilcan/sim_command.cpp)
  target_link_libraries(ilcan PRIVATE ilcan::sim)
  target_compile_definitions(ilcan PRIVATE ILCAN_HAVE_SIM=1)
endif()

# The deployment binary: drivers, rt, control and config only — no model, simulator or Eigen.
find_package(Threads REQUIRED)
add_executable(ilcan-rt ${CMAKE_CURRENT_SOURCE_DIR}/ilcan-rt/main.cpp)
target_link_libraries(ilcan-rt PRIVATE ilcan::drivers ilcan::io ilcan::rt ilcan::control ilcan::config
                      CLI11::CLI11 Threads::Threads ilcan_warnings)
install(TARGETS ilcan-rt RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
