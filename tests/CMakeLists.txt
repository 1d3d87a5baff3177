find_package(GTest REQUIRED)
include(GoogleTest)

set(BASRELIEF_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Shared real models and normal maps")

add_executable(basrelief_tests
  test_io.cpp
  test_sampling.cpp
  test_reconstruct.cpp
  test_export.cpp
  test_geometry.cpp
  test_features.cpp
  test_metrics.cpp
  test_render.cpp
)
# OpenEXR writes the EXR files OpenCV cannot (tiles, offset data windows, half floats).
target_link_libraries(basrelief_tests PRIVATE basrelief GTest::gtest_main ${OpenCV_LIBS} OpenEXR::OpenEXR z)
target_compile_definitions(basrelief_tests PRIVATE
  BASRELIEF_DATA_DIR="${BASRELIEF_DATA_DIR}")
gtest_discover_tests(basrelief_tests DISCOVERY_TIMEOUT 60)

add_executable(basrelief_cli_tests test_cli.cpp)
target_link_libraries(basrelief_cli_tests PRIVATE basrelief GTest::gtest_main nlohmann_json::nlohmann_json ${OpenCV_LIBS} z)
target_compile_definitions(basrelief_cli_tests PRIVATE
  BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
  BASRELIEF_DATA_DIR="${BASRELIEF_DATA_DIR}"
  BASRELIEF_EXAMPLE="${PROJECT_SOURCE_DIR}/examples/medallion.png")
add_dependencies(basrelief_cli_tests basrelief_cli)
gtest_discover_tests(basrelief_cli_tests DISCOVERY_TIMEOUT 60)
