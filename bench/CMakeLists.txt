add_executable(bench_full bench_full.cpp)
target_link_libraries(bench_full PRIVATE basrelief nlohmann_json::nlohmann_json)
target_compile_definitions(bench_full PRIVATE BASRELIEF_CLI="$<TARGET_FILE:basrelief_cli>")
add_dependencies(bench_full basrelief_cli)
