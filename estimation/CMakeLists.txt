# ilcan::estimation — offline load-side state estimation from a captured trace: trace → one
# sample grid at the control period, rough estimate (eq. 35), inverse differential kinematics
# with the accelerometer (eq. 37–41), per-joint kinematic Kalman filter + RTS smoother + EM
# (eq. 42–43). Uses model (kinematics, elastic joints) and drivers (log reader, PDO codecs).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
file(GLOB ILCAN_ESTIMATION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_estimation STATIC ${ILCAN_ESTIMATION_SOURCES})
add_library(ilcan::estimation ALIAS ilcan_estimation)
set_target_properties(ilcan_estimation PROPERTIES EXPORT_NAME estimation POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_estimation PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_estimation PUBLIC cxx_std_20)
target_link_libraries(ilcan_estimation
  PUBLIC ilcan::model ilcan::drivers ilcan::config Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_estimation EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
