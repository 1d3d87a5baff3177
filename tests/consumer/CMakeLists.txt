# A project that uses basrelief the way README.md shows, built by run.cmake (ctest -L install)
# with the README's library snippet as CONSUMER_SOURCE.
cmake_minimum_required(VERSION 3.21)
project(basrelief_consumer LANGUAGES CXX)

set(CONSUMER_SOURCE "" CACHE FILEPATH "The C++ file to build (the README's snippet)")
set(CONSUMER_BASRELIEF_SOURCE "" CACHE PATH "If set, use basrelief as a subproject from here")

if(CONSUMER_BASRELIEF_SOURCE)
  add_subdirectory("${CONSUMER_BASRELIEF_SOURCE}" basrelief)
else()
  find_package(basrelief REQUIRED)
endif()

add_executable(consumer "${CONSUMER_SOURCE}")
target_link_libraries(consumer PRIVATE basrelief::basrelief)
