cmake_minimum_required(VERSION 3.20)
project(basrelief VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(BASRELIEF_TESTS "Build the tests" ON)
option(BASRELIEF_BENCH "Build the benchmarks" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
# EXR is read and written with OpenEXR itself: OpenCV refuses EXR unless an environment variable
# is set, which a library must not do.
find_package(OpenEXR 3 REQUIRED CONFIG)
find_package(CGAL REQUIRED)
find_package(assimp REQUIRED)
find_package(embree 3 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenMP REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)

add_compile_options(-Wall -Wextra -Wpedantic)

add_library(basrelief
  src/core/atomic_file.cpp
  src/core/image_codec.cpp
  src/core/geometry.cpp
  src/io/normal_image.cpp
  src/io/mesh_reader.cpp
  src/render/analytic.cpp
  src/render/render_model.cpp
  src/features/features.cpp
  src/sampling/grid_mesh.cpp
  src/sampling/cvt.cpp
  src/sampling/adaptive_mesh.cpp
  src/sampling/error_mesh.cpp
  src/reconstruct/assembly.cpp
  src/reconstruct/dct_preconditioner.cpp
  src/reconstruct/multigrid.cpp
  src/reconstruct/blending_solver.cpp
  src/reconstruct/reconstruct.cpp
  src/export/mesh_writer.cpp
  src/export/solid.cpp
  src/export/heightmap.cpp
  src/export/scale.cpp
  src/export/pictures.cpp
  src/metrics/height_error.cpp
  src/pipeline/pipeline.cpp
  src/pipeline/report.cpp
)
target_include_directories(basrelief PUBLIC include PRIVATE src)
target_link_libraries(basrelief
  PUBLIC Eigen3::Eigen
  PRIVATE ${OpenCV_LIBS} OpenEXR::OpenEXR z embree CGAL::CGAL assimp::assimp PkgConfig::FFTW3
    OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
# CGAL's headers are noisy under -Wpedantic; keep warnings for our own code.
set_source_files_properties(src/export/solid.cpp src/sampling/adaptive_mesh.cpp src/sampling/error_mesh.cpp
  PROPERTIES COMPILE_OPTIONS "-Wno-pedantic")

add_executable(basrelief_cli app/main.cpp)
set_target_properties(basrelief_cli PROPERTIES OUTPUT_NAME basrelief)
target_link_libraries(basrelief_cli PRIVATE basrelief CLI11::CLI11 nlohmann_json::nlohmann_json)

# Renders the example normal image that ships in examples/.
add_executable(make_example_scene examples/make_example_scene.cpp)
target_link_libraries(make_example_scene PRIVATE basrelief)

if(BASRELIEF_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BASRELIEF_BENCH)
  add_subdirectory(bench)
endif()
add_subdirectory(python)
