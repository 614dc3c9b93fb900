# ilcan::sim — device-side emulators that sit on any CanBus: CANopen object dictionary,
# SDO server, NMT slave, heartbeat/EMCY producers, PDOs, the CiA 402 drive emulator and the
# end-effector IMU node, the device rig, and the coupled elastic-joint plant of eq. (1).
file(GLOB ILCAN_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_sim STATIC ${ILCAN_SIM_SOURCES})
add_library(ilcan::sim ALIAS ilcan_sim)
set_target_properties(ilcan_sim PROPERTIES EXPORT_NAME sim POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_sim PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_sim PUBLIC cxx_std_20)
target_link_libraries(ilcan_sim PUBLIC ilcan::drivers ilcan::io ilcan::config ilcan::model PRIVATE $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_sim EXPORT ilcanTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
