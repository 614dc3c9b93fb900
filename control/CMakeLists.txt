# ilcan::control — the control law of the real-time path (discrete PID, table player) and the
# tables file (reader/writer, configure time). Uses ilcan::config only; no Eigen in this part.
file(GLOB ILCAN_CONTROL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_control STATIC ${ILCAN_CONTROL_SOURCES})
add_library(ilcan::control ALIAS ilcan_control)
set_target_properties(ilcan_control PROPERTIES EXPORT_NAME control POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_control PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_control PUBLIC cxx_std_20)
target_link_libraries(ilcan_control PUBLIC ilcan::config ilcan::io PRIVATE $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_control EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
