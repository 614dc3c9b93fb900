# A project outside the ilcan tree, built against the installed tree by scripts/test.sh:
# proves that find_package(ilcan) and ilcan::drivers / ilcan::config work for users.
cmake_minimum_required(VERSION 3.25)
project(outside_ilcan LANGUAGES CXX)
find_package(ilcan 0.1 REQUIRED)
add_executable(outside_ilcan main.cpp)
target_link_libraries(outside_ilcan PRIVATE ilcan::drivers ilcan::config ilcan::rt ilcan::model)
