# The install test (ctest -L install): installs the build tree into a fresh prefix, then builds
# README.md's library snippet against it twice, with find_package(basrelief) and with
# pkg-config, and runs both; finally configures basrelief as a subproject of the consumer.
#
# cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DWORK_DIR=... -DCXX=... [-DCONFIG=...]
#       [-DGENERATOR=...] -P run.cmake
#
# The snippet is the ```cpp block between <!-- consumer-snippet begin --> and
# <!-- consumer-snippet end --> in README.md. It is run as `consumer NORMALS OUT.ply` on
# examples/medallion.png, must exit 0, write OUT.ply and print "<V> vertices, <F> triangles"
# matching the file.
cmake_minimum_required(VERSION 3.21)

foreach(var BUILD_DIR SOURCE_DIR WORK_DIR CXX)
  if(NOT ${var})
    message(FATAL_ERROR "run.cmake needs -D${var}=...")
  endif()
endforeach()
if(NOT CONFIG)
  set(CONFIG Release)
endif()
set(generator_args)
if(GENERATOR)
  set(generator_args -G "${GENERATOR}")
endif()

# Everything below must work without help: the installed programs find libbasrelief through
# their RUNPATH, not through an inherited LD_LIBRARY_PATH.
unset(ENV{LD_LIBRARY_PATH})

function(run)
  cmake_parse_arguments(PARSE_ARGV 0 arg "" "WHAT;OUTPUT" "COMMAND")
  execute_process(COMMAND ${arg_COMMAND} RESULT_VARIABLE rc OUTPUT_VARIABLE out
    ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    list(JOIN arg_COMMAND " " command)
    message(FATAL_ERROR "${arg_WHAT} failed (${rc}):\n${command}\n${out}")
  endif()
  if(arg_OUTPUT)
    set(${arg_OUTPUT} "${out}" PARENT_SCOPE)
  endif()
endfunction()

# Runs a consumer binary on the example image and checks what it printed against the PLY it
# wrote.
function(check_consumer exe name)
  set(mesh "${WORK_DIR}/${name}.ply")
  run(WHAT "the ${name} consumer" OUTPUT out
    COMMAND "${exe}" "${SOURCE_DIR}/examples/medallion.png" "${mesh}")
  if(NOT out MATCHES "([0-9]+) vertices, ([0-9]+) triangles")
    message(FATAL_ERROR "the ${name} consumer did not print \"<V> vertices, <F> triangles\":\n${out}")
  endif()
  set(vertices ${CMAKE_MATCH_1})
  set(triangles ${CMAKE_MATCH_2})
  if(NOT EXISTS "${mesh}")
    message(FATAL_ERROR "the ${name} consumer wrote no ${mesh}")
  endif()
  file(STRINGS "${mesh}" header REGEX "^element (vertex|face) [0-9]+$" LIMIT_COUNT 2)
  if(NOT header STREQUAL "element vertex ${vertices};element face ${triangles}" OR vertices EQUAL 0
     OR triangles EQUAL 0)
    message(FATAL_ERROR "the ${name} consumer printed ${vertices} vertices, ${triangles} "
      "triangles; ${mesh} has: ${header}")
  endif()
  message(STATUS "${name} consumer: ${out}")
endfunction()

file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
set(prefix "${WORK_DIR}/prefix")

# 1. The snippet, from README.md.
file(READ "${SOURCE_DIR}/README.md" readme)
if(NOT readme MATCHES "<!-- consumer-snippet begin[^>]*-->[ \t\r\n]*```cpp\r?\n(.*)```[ \t\r\n]*<!-- consumer-snippet end -->")
  message(FATAL_ERROR "README.md has no ```cpp block between <!-- consumer-snippet begin --> and "
    "<!-- consumer-snippet end -->")
endif()
set(snippet "${CMAKE_MATCH_1}")
if(snippet MATCHES "```")
  message(FATAL_ERROR "README.md: more than one code block between the consumer-snippet markers")
endif()
set(source "${WORK_DIR}/consumer.cpp")
file(WRITE "${source}" "${snippet}")

# 2. Install, and check the installed CLI starts.
run(WHAT "cmake --install" COMMAND "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}"
  --config "${CONFIG}")
run(WHAT "the installed CLI" COMMAND "${prefix}/bin/basrelief" --version)
# EXR goes through the OpenEXR module and feature lines through the OpenCV module, which the
# installed library opens from its own folder: a tetrahedron rendered to an EXR normal image, then
# made an adaptive relief.
file(WRITE "${WORK_DIR}/tetrahedron.obj"
  "v 0 0 1\nv 1 0 0\nv -0.5 0.87 0\nv -0.5 -0.87 0\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
run(WHAT "the installed CLI writing an EXR" COMMAND "${prefix}/bin/basrelief" render
  "${WORK_DIR}/tetrahedron.obj" -o "${WORK_DIR}/normals.exr" --size 48 -q)
run(WHAT "the installed CLI reading an EXR" COMMAND "${prefix}/bin/basrelief" relief
  "${WORK_DIR}/normals.exr" -o "${WORK_DIR}/exr.stl" --mesh adaptive -q)
# The studio's server, when built, is installed beside the CLI, which starts it from there.
if(EXISTS "${BUILD_DIR}/basrelief-studio")
  run(WHAT "the installed studio server" COMMAND "${prefix}/bin/basrelief-studio" --version)
  # A missing INPUT is the server's to refuse: its message shows the CLI started it.
  execute_process(COMMAND "${prefix}/bin/basrelief" studio "${WORK_DIR}/absent.png" --port 0
    RESULT_VARIABLE rc ERROR_VARIABLE err TIMEOUT 60)
  if(NOT rc EQUAL 2 OR NOT err MATCHES "cannot read")
    message(FATAL_ERROR "basrelief studio did not start the installed server (${rc}): ${err}")
  endif()
endif()

# 3. With CMake: find_package(basrelief) must find the installed package, nothing else.
set(build "${WORK_DIR}/cmake-build")
run(WHAT "configuring the consumer" COMMAND "${CMAKE_COMMAND}" -S "${SOURCE_DIR}/tests/consumer"
  -B "${build}" ${generator_args} -DCMAKE_BUILD_TYPE=${CONFIG} "-DCMAKE_CXX_COMPILER=${CXX}"
  "-DCMAKE_PREFIX_PATH=${prefix}" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF "-DCONSUMER_SOURCE=${source}")
file(STRINGS "${build}/CMakeCache.txt" found REGEX "^basrelief_DIR:")
if(NOT found MATCHES "=${prefix}/")
  message(FATAL_ERROR "find_package(basrelief) did not take the installed package: ${found}")
endif()
run(WHAT "building the consumer" COMMAND "${CMAKE_COMMAND}" --build "${build}" --config "${CONFIG}")
if(EXISTS "${build}/${CONFIG}/consumer")
  check_consumer("${build}/${CONFIG}/consumer" cmake)
else()
  check_consumer("${build}/consumer" cmake)
endif()

# 4. With pkg-config, as a Makefile would.
file(GLOB_RECURSE pc "${prefix}/*/basrelief.pc")
if(NOT pc)
  message(FATAL_ERROR "no basrelief.pc installed under ${prefix}")
endif()
get_filename_component(pc_dir "${pc}" DIRECTORY)
set(ENV{PKG_CONFIG_PATH} "${pc_dir}")
run(WHAT "pkg-config" OUTPUT flags COMMAND pkg-config --cflags --libs basrelief)
run(WHAT "pkg-config" OUTPUT libdir COMMAND pkg-config --variable=libdir basrelief)
string(STRIP "${libdir}" libdir)
separate_arguments(flags UNIX_COMMAND "${flags}")
run(WHAT "compiling the consumer with pkg-config's flags" COMMAND "${CXX}" -std=c++20 -O2
  "${source}" ${flags} "-Wl,-rpath,${libdir}" -o "${WORK_DIR}/consumer-pkg-config")
check_consumer("${WORK_DIR}/consumer-pkg-config" pkg-config)

# 5. As a subproject (configured only; a full build takes minutes): tests and benchmarks off,
#    basrelief::basrelief defined.
set(sub "${WORK_DIR}/subproject-build")
run(WHAT "configuring basrelief as a subproject" OUTPUT out
  COMMAND "${CMAKE_COMMAND}" -S "${SOURCE_DIR}/tests/consumer" -B "${sub}" ${generator_args}
  "-DCMAKE_CXX_COMPILER=${CXX}" "-DCONSUMER_BASRELIEF_SOURCE=${SOURCE_DIR}"
  "-DCONSUMER_SOURCE=${source}")
file(STRINGS "${sub}/CMakeCache.txt" options REGEX "^BASRELIEF_(TESTS|BENCH):BOOL=")
if(NOT options STREQUAL "BASRELIEF_BENCH:BOOL=OFF;BASRELIEF_TESTS:BOOL=OFF")
  message(FATAL_ERROR "as a subproject, tests and benchmarks should be off: ${options}")
endif()
message(STATUS "subproject: configured, tests and benchmarks off")
