# ilcan::study — the experiment layer of the offline tool: lockstep runs of the real controller
# against the virtual robot, and the iteration loop of the study (tables → run → trace →
# estimate → learn). Uses every module below it; only apps/ilcan and tests use it.
file(GLOB ILCAN_STUDY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_study STATIC ${ILCAN_STUDY_SOURCES})
add_library(ilcan::study ALIAS ilcan_study)
set_target_properties(ilcan_study PROPERTIES EXPORT_NAME study POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_study PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_study PUBLIC cxx_std_20)
target_link_libraries(ilcan_study
  PUBLIC ilcan::rt ilcan::sim ilcan::control ilcan::config ilcan::estimation ilcan::ilc ilcan::io
         ilcan::identification
  PRIVATE $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_study EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
