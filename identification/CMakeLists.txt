# ilcan::identification — offline least-squares identification of the tool (mass, centre of
# mass, inertia) and of each joint's motor-side inertia and viscous and Coulomb friction from a
# run's trace (motor positions and torques), with the rigid-body regressor of model/ (issue 18).
# Uses estimation (trace → samples), ilc (zero-phase filters), model, Eigen.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
file(GLOB ILCAN_IDENTIFICATION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_identification STATIC ${ILCAN_IDENTIFICATION_SOURCES})
add_library(ilcan::identification ALIAS ilcan_identification)
set_target_properties(ilcan_identification PROPERTIES EXPORT_NAME identification
                                                      POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_identification PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_identification PUBLIC cxx_std_20)
target_link_libraries(ilcan_identification
  PUBLIC ilcan::estimation ilcan::ilc ilcan::model ilcan::config Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_identification EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
