# ilcan::io — files a user can trust: atomic writes (a whole file, a streamed one, a results
# directory), bounded reads with clear errors, output-over-input refusal. libc only: every
# module may use it.
file(GLOB ILCAN_IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_io STATIC ${ILCAN_IO_SOURCES})
add_library(ilcan::io ALIAS ilcan_io)
set_target_properties(ilcan_io PROPERTIES EXPORT_NAME io POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_io PUBLIC cxx_std_20)
target_link_libraries(ilcan_io PRIVATE $<BUILD_INTERFACE:ilcan_warnings>)
install(TARGETS ilcan_io EXPORT ilcanTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
