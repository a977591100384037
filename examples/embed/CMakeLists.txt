# A C++ program embedding verletpp. Either against an installed package:
#   cmake -S examples/embed -B build/embed -DCMAKE_PREFIX_PATH=<install prefix>
# or straight from a source checkout:
#   cmake -S examples/embed -B build/embed -DVERLETPP_SOURCE_DIR=<checkout>
cmake_minimum_required(VERSION 3.18)
project(falling_pile LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
if(VERLETPP_SOURCE_DIR)
  add_subdirectory(${VERLETPP_SOURCE_DIR} verletpp)
else()
  find_package(verletpp CONFIG REQUIRED)
endif()
add_executable(falling_pile main.cpp)
target_link_libraries(falling_pile PRIVATE verletpp::verletpp)
