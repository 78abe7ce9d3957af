# An outside project that uses the installed ups (tests/package/package_test.sh).
cmake_minimum_required(VERSION 3.25)
project(ups_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(ups 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE ups::ups)
