# ilcan::config — robot and run configuration files → validated plain structs. yaml-cpp only.
find_package(yaml-cpp REQUIRED)
file(GLOB ILCAN_CONFIG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_config STATIC ${ILCAN_CONFIG_SOURCES})
add_library(ilcan::config ALIAS ilcan_config)
set_target_properties(ilcan_config PROPERTIES EXPORT_NAME config POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_config PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_config PUBLIC cxx_std_20)
target_link_libraries(ilcan_config PUBLIC ilcan::io PRIVATE $<BUILD_INTERFACE:ilcan_warnings> yaml-cpp)
install(TARGETS ilcan_config EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES default.yaml fd.yaml m16ib20.urdf ilcan.dbc DESTINATION ${CMAKE_INSTALL_DATADIR}/ilcan/config)
