# ilcan::model — robot description: URDF → KDL chain, kinematics and rigid-body dynamics of the
# load side, elastic-joint parameters and the decoupled transfer functions of eq. (3)–(5).
# Eigen, KDL (orocos-kdl) and urdfdom; the config structs for parameters.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(orocos_kdl REQUIRED)   # defines no imported target: link the library name
find_package(urdfdom REQUIRED)      # urdfdom::urdfdom_model
find_package(console_bridge REQUIRED)  # urdfdom's messages, caught while parsing
file(GLOB ILCAN_MODEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_model STATIC ${ILCAN_MODEL_SOURCES})
add_library(ilcan::model ALIAS ilcan_model)
set_target_properties(ilcan_model PROPERTIES EXPORT_NAME model POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_model PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_model PUBLIC cxx_std_20)
target_link_libraries(ilcan_model
  PUBLIC ilcan::config ilcan::io Eigen3::Eigen orocos-kdl
  PRIVATE urdfdom::urdfdom_model console_bridge::console_bridge $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_model EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
