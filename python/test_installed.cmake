# The installed Python module (ctest -L python): installs the build tree into a fresh prefix and
# runs a relief with the module from there, found only through PYTHONPATH as the README says.
#
# cmake -DBUILD_DIR=... -DPREFIX=... -DPYTHON=... -DPACKAGE_DIR=... [-DCONFIG=...] -P this
cmake_minimum_required(VERSION 3.21)

foreach(var BUILD_DIR PREFIX PYTHON PACKAGE_DIR)
  if(NOT ${var})
    message(FATAL_ERROR "test_installed.cmake needs -D${var}=...")
  endif()
endforeach()
if(NOT CONFIG)
  set(CONFIG Release)
endif()
unset(ENV{LD_LIBRARY_PATH})
unset(ENV{PYTHONPATH})

file(REMOVE_RECURSE "${PREFIX}")
execute_process(COMMAND ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${PREFIX}"
  --config "${CONFIG}" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc}):\n${out}")
endif()

if(IS_ABSOLUTE "${PACKAGE_DIR}")
  message(FATAL_ERROR "BASRELIEF_PYTHON_INSTALL_DIR is absolute (${PACKAGE_DIR}): the test "
    "installs into a temporary prefix and cannot check it")
endif()
set(ENV{PYTHONPATH} "${PREFIX}/${PACKAGE_DIR}")
set(script [=[
import os, sys
import numpy as np
import basrelief
prefix = os.path.realpath(sys.argv[1])
assert os.path.realpath(basrelief.__file__).startswith(prefix), basrelief.__file__
row, col = np.mgrid[0:40, 0:40]
x, y = col + 0.5 - 20, 20 - (row + 0.5)
inside = x**2 + y**2 < 15**2
n = np.dstack([x, y, np.sqrt(np.maximum(18.0**2 - x**2 - y**2, 1.0))])
n /= np.linalg.norm(n, axis=2, keepdims=True)
r = basrelief.relief(n, inside, mode="full", beta=0)
assert r.heights.max() > 5, r.heights.max()
print(basrelief.__version__, len(r.triangles), "triangles")
]=])
# Run from the prefix: `python -c` puts its working directory first on sys.path.
execute_process(COMMAND "${PYTHON}" -c "${script}" "${PREFIX}" WORKING_DIRECTORY "${PREFIX}"
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the installed module failed (${rc}):\n${out}")
endif()
message(STATUS "installed module: ${out}")
