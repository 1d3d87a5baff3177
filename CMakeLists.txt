# 3.21 for PROJECT_IS_TOP_LEVEL (Debian 12 has 3.25).
cmake_minimum_required(VERSION 3.21)
project(basrelief VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(PROJECT_IS_TOP_LEVEL)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
  set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
endif()

# Tests and benchmarks are for basrelief's own development: off when it is a subproject.
option(BASRELIEF_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(BASRELIEF_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(BASRELIEF_INSTALL "Generate the install rules" ON)
option(BASRELIEF_FUZZ "Build the libFuzzer harnesses in tests/fuzz (clang; instruments everything)" OFF)
if(BASRELIEF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "BASRELIEF_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage for libFuzzer and ASan + UBSan in the library too, where the bugs are.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
# core and imgproc only (Canny, distance transform, drawing): imgcodecs pulls in GDAL and some 120
# more shared libraries, which cost every run of the command 0.1 s of dynamic loading. PNG and TIFF
# are read and written with libpng and libtiff themselves (tests/ finds imgcodecs for its fixtures).
find_package(OpenCV REQUIRED COMPONENTS core imgproc)
find_package(PNG REQUIRED)
# EXR is read and written with OpenEXR itself: OpenCV refuses EXR unless an environment variable
# is set, which a library must not do.
find_package(OpenEXR 3 REQUIRED CONFIG)
# CGAL's exact fallback with Boost.Multiprecision (headers) instead of GMP: basrelief only uses
# the kernel with exact predicates and inexact constructions, whose exact path runs in the rare
# near-degenerate cases, and GMP would be one more shared library loaded by every run.
set(CGAL_DISABLE_GMP ON)
find_package(CGAL REQUIRED)
find_package(assimp REQUIRED)  # tests and bench_read only: the reference the mesh readers are checked against
find_package(embree 3 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenMP REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
# libtiff 4.5 for TIFFOpenOptions: handlers of each handle's own instead of global ones.
pkg_check_modules(TIFF REQUIRED IMPORTED_TARGET libtiff-4>=4.5)
# Whole-buffer inflate for the common PNG (src/core/png_codec.cpp): three times zlib's speed.
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# 3MF output (lib3mf, the 3MF Consortium's library; Debian ships version 1). Its header is
# compiled against; the library is loaded by name when the first 3MF file is written
# (src/export/mesh_writer.cpp says why), so it is not linked.
pkg_check_modules(LIB3MF REQUIRED lib3MF)
string(REGEX MATCH "^[0-9]+" LIB3MF_SOVERSION "${LIB3MF_VERSION}")
# CHOLMOD (SuiteSparse) for schuller2014's factorise-once ADMM; Debian 12's SuiteSparse 5.12 ships
# neither CMake nor pkg-config files, so it is found by its header and libraries.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
# AMD (SuiteSparse, CHOLMOD's own dependency): the ordering of the adaptive meshes' LDL^T.
find_library(AMD_LIBRARY amd REQUIRED)
find_library(FFTW3_LIBRARY fftw3 HINTS ${FFTW3_LIBRARY_DIRS} REQUIRED)
find_library(EMBREE_LIBRARY embree3 REQUIRED)
find_library(TIFF_LIBRARY tiff HINTS ${TIFF_LIBRARY_DIRS} REQUIRED)

# Embree, FFTW, CHOLMOD, AMD and libtiff are loaded by soname on their first call, not linked
# (src/core/deferred_libraries.cpp says why): the soname of each library found here.
function(basrelief_soname variable library)
  get_filename_component(real "${library}" REALPATH)
  get_filename_component(file "${real}" NAME)
  string(REGEX MATCH "^lib[^.]+\\.so\\.[0-9]+" soname "${file}")
  if(NOT soname)
    message(FATAL_ERROR "cannot tell the soname of ${library} (${file})")
  endif()
  set(${variable} ${soname} PARENT_SCOPE)
endfunction()
basrelief_soname(EMBREE_SONAME ${EMBREE_LIBRARY})
basrelief_soname(FFTW3_SONAME ${FFTW3_LIBRARY})
basrelief_soname(CHOLMOD_SONAME ${CHOLMOD_LIBRARY})
basrelief_soname(AMD_SONAME ${AMD_LIBRARY})
basrelief_soname(TIFF_SONAME ${TIFF_LIBRARY})

add_compile_options(-Wall -Wextra -Wpedantic)

# Shared, so that consumers link only basrelief and Eigen: OpenCV, CGAL, Embree, Assimp, FFTW and
# OpenMP stay private dependencies of libbasrelief.so (see cmake/install.cmake).
add_library(basrelief SHARED
  src/core/atomic_file.cpp
  src/core/image_codec.cpp
  src/core/modules.cpp
  src/core/png_codec.cpp
  src/core/first_touch.cpp
  src/core/tiff_codec.cpp
  src/core/geometry.cpp
  src/core/ray_scene.cpp
  src/io/background.cpp
  src/io/image_input.cpp
  src/io/normal_image.cpp
  src/io/depth_image.cpp
  src/io/label_image.cpp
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
  src/reconstruct/aggregation_amg.cpp
  src/reconstruct/blending_solver.cpp
  src/reconstruct/conjugate_gradients.cpp
  src/reconstruct/grid_solve.cpp
  src/reconstruct/reconstruct.cpp
  src/reconstruct/sparse_ldlt.cpp
  src/export/mesh_writer.cpp
  src/export/solid.cpp
  src/export/heightmap.cpp
  src/export/scale.cpp
  src/export/pictures.cpp
  src/export/colored_mesh.cpp
  src/metrics/height_error.cpp
  src/metrics/surface_distance.cpp
  src/metrics/appearance.cpp
  src/metrics/heatmap.cpp
  src/methods/depth_filters.cpp
  src/methods/weyrich2007.cpp
  src/methods/sun2009.cpp
  src/methods/schuller2014.cpp
  src/methods/ji2014.cpp
  src/pipeline/pipeline.cpp
  src/pipeline/report.cpp
  src/edit/brushes.cpp
)
add_library(basrelief::basrelief ALIAS basrelief)
target_include_directories(basrelief
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE src)
target_compile_features(basrelief PUBLIC cxx_std_20)
# While the version is 0.x every minor version may break the ABI.
set_target_properties(basrelief PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
target_link_libraries(basrelief
  PUBLIC Eigen3::Eigen
  PRIVATE PNG::PNG PkgConfig::DEFLATE z CGAL::CGAL
    ${CMAKE_DL_LIBS} OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
# Headers only: the libraries are opened on first use (src/core/deferred_libraries.cpp). Off,
# they are linked as usual: `make sanitize` turns it off, because LeakSanitizer's tracer crashes
# at exit (signal 11) in a process that opened Embree with dlopen (the same tests pass with
# Embree loaded at start).
option(BASRELIEF_DEFER_LIBRARIES "Open Embree, FFTW, CHOLMOD, AMD and libtiff on first use instead of linking them" ON)
target_include_directories(basrelief PRIVATE ${CHOLMOD_INCLUDE_DIR} ${FFTW3_INCLUDE_DIRS}
  ${TIFF_INCLUDE_DIRS} $<TARGET_PROPERTY:embree,INTERFACE_INCLUDE_DIRECTORIES>)
if(BASRELIEF_DEFER_LIBRARIES)
  target_sources(basrelief PRIVATE src/core/deferred_libraries.cpp)
else()
  target_link_libraries(basrelief PRIVATE embree PkgConfig::FFTW3 ${CHOLMOD_LIBRARY} ${AMD_LIBRARY}
    PkgConfig::TIFF)
endif()
set_source_files_properties(src/core/deferred_libraries.cpp PROPERTIES COMPILE_DEFINITIONS
  "BASRELIEF_EMBREE_SONAME=\"${EMBREE_SONAME}\";BASRELIEF_FFTW_SONAME=\"${FFTW3_SONAME}\";BASRELIEF_CHOLMOD_SONAME=\"${CHOLMOD_SONAME}\";BASRELIEF_AMD_SONAME=\"${AMD_SONAME}\";BASRELIEF_TIFF_SONAME=\"${TIFF_SONAME}\"")
# Every symbol resolved at link time: a function of a deferred library without its forwarder
# fails here, not in a user's run. (Not under libFuzzer: clang leaves the sanitizers' runtime to
# the executable.)
if(NOT BASRELIEF_FUZZ)
  target_link_options(basrelief PRIVATE -Wl,--no-undefined)
endif()
set_source_files_properties(src/export/mesh_writer.cpp PROPERTIES
  INCLUDE_DIRECTORIES "${LIB3MF_INCLUDE_DIRS}"
  COMPILE_DEFINITIONS BASRELIEF_LIB3MF_SONAME="lib3MF.so.${LIB3MF_SOVERSION}")
# CGAL's headers are noisy under -Wpedantic; keep warnings for our own code.
set_source_files_properties(src/export/solid.cpp src/sampling/adaptive_mesh.cpp src/sampling/error_mesh.cpp
  src/metrics/surface_distance.cpp PROPERTIES COMPILE_OPTIONS "-Wno-pedantic")

# basrelief's modules (src/core/modules.h): the code that uses OpenEXR and OpenCV, each a library
# of its own that libbasrelief opens from its own folder (else the install's library folder) when
# a stage first needs it. Everything that runs libbasrelief depends on `basrelief_modules`.
set(BASRELIEF_MODULE_SUFFIX ".so.${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}")
set(BASRELIEF_EXR_MODULE "libbasrelief_exr${BASRELIEF_MODULE_SUFFIX}")
set(BASRELIEF_OPENCV_MODULE "libbasrelief_cv${BASRELIEF_MODULE_SUFFIX}")
add_library(basrelief_exr MODULE src/core/exr_module.cpp)
target_link_libraries(basrelief_exr PRIVATE basrelief OpenEXR::OpenEXR)
set_target_properties(basrelief_exr PROPERTIES OUTPUT_NAME ${BASRELIEF_EXR_MODULE})
add_library(basrelief_cv MODULE src/core/opencv_module.cpp src/export/triangulation_picture.cpp
  src/metrics/heatmap_picture.cpp)
target_link_libraries(basrelief_cv PRIVATE basrelief ${OpenCV_LIBS})
set_target_properties(basrelief_cv PROPERTIES OUTPUT_NAME ${BASRELIEF_OPENCV_MODULE})
foreach(module basrelief_exr basrelief_cv)
  set_target_properties(${module} PROPERTIES PREFIX "" SUFFIX ""
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  target_include_directories(${module} PRIVATE src)
  if(NOT BASRELIEF_FUZZ)
    target_link_options(${module} PRIVATE -Wl,--no-undefined)
  endif()
endforeach()
add_custom_target(basrelief_modules DEPENDS basrelief_exr basrelief_cv)
set_source_files_properties(src/core/image_codec.cpp PROPERTIES COMPILE_DEFINITIONS
  "BASRELIEF_EXR_MODULE=\"${BASRELIEF_EXR_MODULE}\"")
set_source_files_properties(src/core/modules.cpp PROPERTIES COMPILE_DEFINITIONS
  "BASRELIEF_MODULE_DIR=\"${CMAKE_INSTALL_FULL_LIBDIR}\";BASRELIEF_OPENCV_MODULE=\"${BASRELIEF_OPENCV_MODULE}\"")

# The subcommands, shared by `basrelief` and `basrelief-studio` (below).
add_library(basrelief_commands OBJECT app/cli.cpp app/output_files.cpp app/relief_command.cpp
  app/render_command.cpp app/compare_command.cpp app/batch_command.cpp)
target_link_libraries(basrelief_commands PUBLIC basrelief CLI11::CLI11 nlohmann_json::nlohmann_json
  OpenMP::OpenMP_CXX)
add_dependencies(basrelief_commands basrelief_modules)
add_executable(basrelief_cli app/main.cpp)
set_target_properties(basrelief_cli PROPERTIES OUTPUT_NAME basrelief)
target_link_libraries(basrelief_cli PRIVATE basrelief_commands)

# `basrelief studio` (issue 15): a local HTTP server (cpp-httplib) and a page with three.js.
# Debian builds cpp-httplib as a shared library with a header whose class layouts depend on the
# feature macros its pkg-config file sets (TLS, zlib, brotli): found by pkg-config so they match.
# three.js (and playwright-core, for the browser test) come from npm: `npm ci` installs the
# versions web/package-lock.json pins into the build tree; the page's files and three's module
# build are then compiled into the binary, so nothing is fetched or read from disk at run time.
option(BASRELIEF_STUDIO "Build `basrelief studio` (needs cpp-httplib and npm)" ON)
if(BASRELIEF_STUDIO)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
  find_program(NPM_EXECUTABLE npm REQUIRED)
  set(BASRELIEF_WEB_DIR ${CMAKE_CURRENT_BINARY_DIR}/web)
  set(web_stamp ${BASRELIEF_WEB_DIR}/node_modules/.package-lock.json)
  file(MAKE_DIRECTORY ${BASRELIEF_WEB_DIR})
  add_custom_command(OUTPUT ${web_stamp}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/web/package.json
      ${CMAKE_CURRENT_SOURCE_DIR}/web/package-lock.json ${BASRELIEF_WEB_DIR}
    COMMAND ${NPM_EXECUTABLE} ci --no-audit --no-fund --loglevel=error
    COMMAND ${CMAKE_COMMAND} -E touch ${web_stamp}
    WORKING_DIRECTORY ${BASRELIEF_WEB_DIR}
    DEPENDS web/package.json web/package-lock.json
    COMMENT "npm ci: three.js for the studio's page, playwright-core for its browser test")
  set(three ${BASRELIEF_WEB_DIR}/node_modules/three)
  set(studio_assets
    "/|text/html|${CMAKE_CURRENT_SOURCE_DIR}/web/index.html"
    "/studio.js|text/javascript|${CMAKE_CURRENT_SOURCE_DIR}/web/studio.js"
    "/studio.css|text/css|${CMAKE_CURRENT_SOURCE_DIR}/web/studio.css"
    "/examples/medallion.png|image/png|${CMAKE_CURRENT_SOURCE_DIR}/examples/medallion.png"
    "/three/three.module.js|text/javascript|${three}/build/three.module.js"
    "/three/three.core.js|text/javascript|${three}/build/three.core.js"
    "/three/OrbitControls.js|text/javascript|${three}/examples/jsm/controls/OrbitControls.js"
    "/three/LICENSE|text/plain|${three}/LICENSE")
  set(studio_asset_files ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html
    ${CMAKE_CURRENT_SOURCE_DIR}/web/studio.js ${CMAKE_CURRENT_SOURCE_DIR}/web/studio.css
    ${CMAKE_CURRENT_SOURCE_DIR}/examples/medallion.png)
  file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/studio_assets.list CONTENT "${studio_assets}")
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/studio_assets.cpp
    COMMAND ${CMAKE_COMMAND} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/studio_assets.cpp
      -DLIST=${CMAKE_CURRENT_BINARY_DIR}/studio_assets.list
      -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_assets.cmake
    DEPENDS ${studio_asset_files} ${web_stamp} ${CMAKE_CURRENT_BINARY_DIR}/studio_assets.list
      cmake/embed_assets.cmake
    COMMENT "Embedding the studio's page and three.js")
  # The readers of the page's JSON on their own, for the fuzz harness too.
  add_library(basrelief_studio_params STATIC app/studio/studio_params.cpp)
  target_include_directories(basrelief_studio_params PUBLIC app)
  target_link_libraries(basrelief_studio_params PUBLIC basrelief nlohmann_json::nlohmann_json)
  # The server is an executable of its own, `basrelief-studio`, which `basrelief studio` starts
  # (exec, from the same folder): linked into `basrelief`, cpp-httplib and the TLS and brotli
  # libraries it needs cost every run of the command 1.6 ms of its 14 ms start-up.
  add_executable(basrelief_studio app/main.cpp app/studio_command.cpp app/studio/studio_server.cpp
    ${CMAKE_CURRENT_BINARY_DIR}/studio_assets.cpp)
  set_target_properties(basrelief_studio PROPERTIES OUTPUT_NAME basrelief-studio)
  target_include_directories(basrelief_studio PRIVATE app app/studio)
  target_compile_definitions(basrelief_studio PRIVATE BASRELIEF_STUDIO=1 BASRELIEF_STUDIO_SERVER=1)
  target_link_libraries(basrelief_studio PRIVATE basrelief_commands basrelief_studio_params
    PkgConfig::HTTPLIB)
  target_sources(basrelief_cli PRIVATE app/studio_command.cpp)
  target_include_directories(basrelief_cli PRIVATE app)
  target_compile_definitions(basrelief_cli PRIVATE BASRELIEF_STUDIO=1)
  # `basrelief studio` needs its server beside it.
  add_dependencies(basrelief_cli basrelief_studio)
endif()

# Renders the example normal image that ships in examples/.
add_executable(make_example_scene examples/make_example_scene.cpp)
target_link_libraries(make_example_scene PRIVATE basrelief)
# Several reliefs in one picture (scripts/methods.sh).
add_executable(side_by_side examples/side_by_side.cpp)
target_link_libraries(side_by_side PRIVATE basrelief)

if(BASRELIEF_INSTALL)
  include(cmake/install.cmake)
endif()

if(BASRELIEF_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BASRELIEF_BENCH)
  add_subdirectory(bench)
endif()
if(BASRELIEF_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
add_subdirectory(python)
