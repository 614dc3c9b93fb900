# ilcan::ilc — offline learning: feedforward design F1/F2 and the iteration-0 tables (eq. 7–13),
# zero-phase Q filters, learning filters L (eq. 22, 26), hybrid gains (eq. 31), the four
# settings, the convergence check β (eq. 16, 23, 27), the tables update with divergence guard.
# Uses control (tables), model (nominal models, inverse dynamics) and Eigen.
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)  # LearnState file (learn_state.cpp)
file(GLOB ILCAN_ILC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_ilc STATIC ${ILCAN_ILC_SOURCES})
add_library(ilcan::ilc ALIAS ilcan_ilc)
set_target_properties(ilcan_ilc PROPERTIES EXPORT_NAME ilc POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_ilc PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_ilc PUBLIC cxx_std_20)
target_link_libraries(ilcan_ilc
  PUBLIC ilcan::control ilcan::model ilcan::config ilcan::io Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:ilcan_warnings> yaml-cpp)
install(TARGETS ilcan_ilc EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
