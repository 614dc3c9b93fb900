# ilcan::drivers — CAN frames, buses (SocketCAN, simulated), link setup, candump logs,
# bus-load model. Depends on libc and libsocketcan only.
file(GLOB ILCAN_DRIVERS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ilcan_drivers STATIC ${ILCAN_DRIVERS_SOURCES})
add_library(ilcan::drivers ALIAS ilcan_drivers)
set_target_properties(ilcan_drivers PROPERTIES EXPORT_NAME drivers POSITION_INDEPENDENT_CODE ON)
target_include_directories(ilcan_drivers PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(ilcan_drivers PUBLIC cxx_std_20)
# libsocketcan (netlink link setup) is a plain C library found by the linker.
# zlib inflates BLF containers (blf_log.cpp).
find_package(ZLIB REQUIRED)
target_link_libraries(ilcan_drivers PRIVATE $<BUILD_INTERFACE:ilcan_warnings> PUBLIC socketcan ZLIB::ZLIB)
install(TARGETS ilcan_drivers EXPORT ilcanTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
