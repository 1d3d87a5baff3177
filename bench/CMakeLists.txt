# The benchmarks call the library in-process, each measured run in a forked child (bench_util.h).
# bench_full and bench_adaptive also time the command's process start-up for their "wall" column.
add_executable(bench_full bench_full.cpp)
target_link_libraries(bench_full PRIVATE basrelief nlohmann_json::nlohmann_json)
target_compile_definitions(bench_full PRIVATE BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>")
add_dependencies(bench_full basrelief_cli)

add_executable(bench_adaptive bench_adaptive.cpp)
target_link_libraries(bench_adaptive PRIVATE basrelief nlohmann_json::nlohmann_json)
target_compile_definitions(bench_adaptive PRIVATE BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
add_dependencies(bench_adaptive basrelief_cli)

add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE basrelief nlohmann_json::nlohmann_json)
target_compile_definitions(bench_render PRIVATE
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

add_executable(bench_error bench_error.cpp)
target_link_libraries(bench_error PRIVATE basrelief nlohmann_json::nlohmann_json)
target_compile_definitions(bench_error PRIVATE
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

# Heightmaps to meshes and the depth-based methods (issue 11); renders its inputs with the command.
add_executable(bench_direct bench_direct.cpp)
target_link_libraries(bench_direct PRIVATE basrelief nlohmann_json::nlohmann_json)
target_compile_definitions(bench_direct PRIVATE BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
add_dependencies(bench_direct basrelief_cli)

# Mesh reading: basrelief's own parsers against Assimp (the reader they replaced).
add_executable(bench_read bench_read.cpp)
target_link_libraries(bench_read PRIVATE basrelief assimp::assimp nlohmann_json::nlohmann_json)
target_compile_definitions(bench_read PRIVATE
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

# The command's heap set-up (app/heap.h), shared with the forked children.
foreach(bench bench_full bench_adaptive bench_error bench_render bench_read bench_direct)
  target_include_directories(${bench} PRIVATE ${PROJECT_SOURCE_DIR}/app)
endforeach()
add_subdirectory(paper)

# schuller2014's deformation on the shared models (issue 12).
add_executable(bench_schuller bench_schuller.cpp)
target_link_libraries(bench_schuller PRIVATE basrelief)
target_compile_definitions(bench_schuller PRIVATE
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")

# How the command scales with the image, against numpy's FFT integration (issue 14). Debian's
# python3 has numpy; one found earlier in PATH (pyenv) may not.
set(BASRELIEF_BENCH_PYTHON /usr/bin/python3 CACHE FILEPATH "python3 with numpy, for bench_scale")
add_executable(bench_scale scale/bench_scale.cpp)
target_link_libraries(bench_scale PRIVATE basrelief nlohmann_json::nlohmann_json)
target_include_directories(bench_scale PRIVATE ${PROJECT_SOURCE_DIR}/app ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(bench_scale PRIVATE BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>"
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  BASRELIEF_BENCH_SCALE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scale"
  BASRELIEF_PYTHON="${BASRELIEF_BENCH_PYTHON}")
add_dependencies(bench_scale basrelief_cli)

# The modules (src/core/modules.h) libbasrelief opens at run time: built before any benchmark.
foreach(bench bench_full bench_adaptive bench_render bench_error bench_direct bench_read
    bench_schuller basrelief_paper)
  add_dependencies(${bench} basrelief_modules)
endforeach()
