# libFuzzer harnesses (issue 9), built with -DBASRELIEF_FUZZ=ON and clang, which also instruments
# the library (see the top-level CMakeLists.txt). Run one with its seed corpus, e.g.
#   build-fuzz/tests/fuzz/fuzz_model -max_total_time=60 build-fuzz/tests/fuzz/corpus/model
# (.ci/run does this for each). Seeds are written by make_fuzz_seeds from small generated
# inputs, no external data.
foreach(harness fuzz_model fuzz_mesh_roundtrip fuzz_normal_image fuzz_depth_image)
  add_executable(${harness} ${harness}.cpp)
  target_link_libraries(${harness} PRIVATE basrelief)
  target_link_options(${harness} PRIVATE -fsanitize=fuzzer)
  add_dependencies(${harness} basrelief_modules)  # opened by libbasrelief at run time
endforeach()

# The studio's request bodies: its parameter and stroke readers (app/studio/studio_params.cpp).
if(TARGET basrelief_studio_params)
  add_executable(fuzz_studio_request fuzz_studio_request.cpp)
  target_link_libraries(fuzz_studio_request PRIVATE basrelief_studio_params)
  target_link_options(fuzz_studio_request PRIVATE -fsanitize=fuzzer)
endif()

find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)  # seeds written by another encoder
add_executable(make_fuzz_seeds make_fuzz_seeds.cpp)
target_link_libraries(make_fuzz_seeds PRIVATE basrelief)
add_dependencies(make_fuzz_seeds basrelief_modules)
target_link_libraries(make_fuzz_seeds PRIVATE ${OpenCV_LIBS} PkgConfig::TIFF)
