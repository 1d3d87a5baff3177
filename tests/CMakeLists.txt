find_package(GTest REQUIRED)
# imgcodecs writes fixtures and reads our files back as an independent decoder; the library itself
# does not link it.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
include(GoogleTest)

set(BASRELIEF_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Shared real models and normal maps")

add_executable(basrelief_tests
  test_io.cpp
  test_image_codec.cpp
  test_sampling.cpp
  test_reconstruct.cpp
  test_export.cpp
  test_geometry.cpp
  test_features.cpp
  test_metrics.cpp
  test_appearance.cpp
  test_heatmap.cpp
  test_render.cpp
  test_pipeline.cpp
  test_methods.cpp
  test_background.cpp
  test_schuller2014.cpp
  test_ji2014.cpp
  test_edit.cpp
)
# OpenEXR writes the EXR files OpenCV cannot (tiles, offset data windows, half floats).
# libpng and libtiff write the files of other writers' layouts (interlaced, tiled, planes, ...);
# test_image_codec.cpp tests the codecs of src/core directly.
# OpenMP: the tests that compare one thread with two set the thread count.
target_link_libraries(basrelief_tests PRIVATE basrelief GTest::gtest_main ${OpenCV_LIBS} OpenEXR::OpenEXR z
  nlohmann_json::nlohmann_json PNG::PNG PkgConfig::TIFF OpenMP::OpenMP_CXX)
target_include_directories(basrelief_tests PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(basrelief_tests PRIVATE
  BASRELIEF_DATA_DIR="${BASRELIEF_DATA_DIR}")
gtest_discover_tests(basrelief_tests DISCOVERY_TIMEOUT 60)

add_executable(basrelief_cli_tests test_cli.cpp test_cli_compare.cpp test_cli_inputs.cpp
  test_cli_schuller.cpp test_cli_ji2014.cpp test_heap.cpp)
target_include_directories(basrelief_cli_tests PRIVATE ${PROJECT_SOURCE_DIR}/app)
target_link_libraries(basrelief_cli_tests PRIVATE basrelief GTest::gtest_main nlohmann_json::nlohmann_json ${OpenCV_LIBS} z
  OpenMP::OpenMP_CXX)  # heap.h faults pages in on OpenMP threads
target_compile_definitions(basrelief_cli_tests PRIVATE
  BASRELIEF_DEFER_LIBRARIES=$<BOOL:${BASRELIEF_DEFER_LIBRARIES}>
  BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
  BASRELIEF_DATA_DIR="${BASRELIEF_DATA_DIR}"
  BASRELIEF_EXAMPLE="${PROJECT_SOURCE_DIR}/examples/medallion.png")
add_dependencies(basrelief_cli_tests basrelief_cli)
gtest_discover_tests(basrelief_cli_tests DISCOVERY_TIMEOUT 60)

# Hostile and broken inputs (issue 9). Links Assimp to compare the mesh readers with it.
add_executable(basrelief_robustness_tests test_robustness.cpp)
target_link_libraries(basrelief_robustness_tests PRIVATE basrelief GTest::gtest_main assimp::assimp z)
target_compile_definitions(basrelief_robustness_tests PRIVATE
  BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
  BASRELIEF_DATA_DIR="${BASRELIEF_DATA_DIR}"
  BASRELIEF_REGRESSIONS="${CMAKE_CURRENT_SOURCE_DIR}/regressions")
add_dependencies(basrelief_robustness_tests basrelief_cli)
# A hang is a failure: no test here takes more than a few seconds.
gtest_discover_tests(basrelief_robustness_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)

# The CLI's output transaction: end to end, and app/output_files.cpp itself.
add_executable(basrelief_cli_output_tests test_cli_outputs.cpp ${PROJECT_SOURCE_DIR}/app/output_files.cpp)
target_include_directories(basrelief_cli_output_tests PRIVATE ${PROJECT_SOURCE_DIR}/app)
target_link_libraries(basrelief_cli_output_tests PRIVATE basrelief GTest::gtest_main)
# The modules (src/core/modules.h), which nothing links.
add_dependencies(basrelief_tests basrelief_modules)
add_dependencies(basrelief_robustness_tests basrelief_modules)
add_dependencies(basrelief_cli_output_tests basrelief_modules)
target_compile_definitions(basrelief_cli_output_tests PRIVATE
  BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
  BASRELIEF_DATA_DIR="${BASRELIEF_DATA_DIR}"
  BASRELIEF_EXAMPLE="${PROJECT_SOURCE_DIR}/examples/medallion.png")
add_dependencies(basrelief_cli_output_tests basrelief_cli)
gtest_discover_tests(basrelief_cli_output_tests DISCOVERY_TIMEOUT 60)

if(BASRELIEF_INSTALL)
  # Installs the build tree into a temporary prefix and builds README.md's library snippet
  # against it with find_package and with pkg-config (tests/consumer/run.cmake).
  add_test(NAME install_consumer
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/install-consumer -DCXX=${CMAKE_CXX_COMPILER}
      -DCONFIG=$<CONFIG> -DGENERATOR=${CMAKE_GENERATOR} -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
  set_tests_properties(install_consumer PROPERTIES LABELS install TIMEOUT 300)
endif()

# The paper report program (bench/paper) on its smoke input.
if(BASRELIEF_BENCH)
  add_executable(basrelief_paper_tests test_paper_report.cpp)
  target_link_libraries(basrelief_paper_tests PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
  target_compile_definitions(basrelief_paper_tests PRIVATE
    BASRELIEF_PAPER="$<TARGET_FILE:basrelief_paper>")
  add_dependencies(basrelief_paper_tests basrelief_paper)
  gtest_discover_tests(basrelief_paper_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()

# `basrelief studio` (issue 15): the server end to end over loopback, on ephemeral ports.
if(BASRELIEF_STUDIO)
  add_executable(basrelief_studio_tests test_studio_server.cpp)
  target_link_libraries(basrelief_studio_tests PRIVATE basrelief GTest::gtest_main
    nlohmann_json::nlohmann_json PkgConfig::HTTPLIB)
  target_compile_definitions(basrelief_studio_tests PRIVATE
    BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
    BASRELIEF_EXAMPLE="${PROJECT_SOURCE_DIR}/examples/medallion.png")
  add_dependencies(basrelief_studio_tests basrelief_cli)
  # Serial: the 20-session load test timed out requests when a heavy test shared the 2 cores
  # (seen once at a load average of 16), and the others start servers of their own.
  gtest_discover_tests(basrelief_studio_tests DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS studio TIMEOUT 180 RUN_SERIAL TRUE)

  # The page in Debian's chromium, headless, driven by playwright-core (installed by the build's
  # `npm ci`); skipped (exit 77) when chromium is not installed. About 15 s.
  find_program(NODE_EXECUTABLE node)
  if(NODE_EXECUTABLE)
    add_test(NAME studio_browser
      COMMAND ${NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/browser/studio_test.mjs
        --cli $<TARGET_FILE:basrelief_cli> --modules ${BASRELIEF_WEB_DIR}/node_modules
        --chromium /usr/bin/chromium)
    set_tests_properties(studio_browser PROPERTIES SKIP_RETURN_CODE 77 LABELS "studio;browser"
      TIMEOUT 240 RUN_SERIAL TRUE)
  endif()
endif()
