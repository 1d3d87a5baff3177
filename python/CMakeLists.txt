# The Python module `basrelief`: a thin pybind11 front end over the library (numpy in and out),
# built into ${build}/python/basrelief/ so that PYTHONPATH=${build}/python finds it, and installed
# by `cmake --install` into BASRELIEF_PYTHON_INSTALL_DIR.

# Debian's python3-numpy and python3-pybind11 belong to Debian's interpreter; one found earlier
# in PATH (pyenv, conda) has neither. -DPython3_EXECUTABLE=... chooses another one.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 3.7 QUIET COMPONENTS Interpreter Development.Module NumPy)
if(Python3_FOUND)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
set(_basrelief_python_default OFF)
if(pybind11_FOUND AND Python3_NumPy_FOUND AND CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(_basrelief_python_default ON)
endif()
option(BASRELIEF_PYTHON
  "Build the Python module (needs python3-dev, python3-pybind11, python3-numpy)"
  ${_basrelief_python_default})
if(NOT BASRELIEF_PYTHON)
  return()
endif()
if(NOT pybind11_FOUND OR NOT Python3_NumPy_FOUND)
  message(FATAL_ERROR "BASRELIEF_PYTHON needs python3-dev, python3-pybind11 and python3-numpy "
    "(scripts/install-deps.sh installs them)")
endif()

include(GNUInstallDirs)
set(BASRELIEF_PYTHON_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/python3/dist-packages" CACHE PATH
  "Where `cmake --install` puts the basrelief Python package (relative to the prefix, or absolute)")

set(_package_dir "${CMAKE_CURRENT_BINARY_DIR}/basrelief")
# NO_EXTRAS: no link-time optimisation of the thin binding (the work is in libbasrelief.so).
pybind11_add_module(_basrelief MODULE NO_EXTRAS basrelief_module.cpp)
add_dependencies(_basrelief basrelief_modules)  # opened by libbasrelief at run time
target_link_libraries(_basrelief PRIVATE basrelief)
target_compile_definitions(_basrelief PRIVATE BASRELIEF_VERSION="${PROJECT_VERSION}")
set_target_properties(_basrelief PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${_package_dir}")

set(_package_files __init__.py __init__.pyi py.typed)
foreach(file IN LISTS _package_files)
  configure_file(basrelief/${file} "${_package_dir}/${file}" COPYONLY)
endforeach()

if(BASRELIEF_INSTALL)
  # The installed module finds libbasrelief.so through a RUNPATH relative to itself (as the CLI
  # does), wherever the tree is installed.
  if(IS_ABSOLUTE "${BASRELIEF_PYTHON_INSTALL_DIR}")
    set(_python_dir "${BASRELIEF_PYTHON_INSTALL_DIR}/basrelief")
  else()
    set(_python_dir "${CMAKE_INSTALL_PREFIX}/${BASRELIEF_PYTHON_INSTALL_DIR}/basrelief")
  endif()
  file(RELATIVE_PATH _python_to_lib "${_python_dir}" "${CMAKE_INSTALL_FULL_LIBDIR}")
  set_target_properties(_basrelief PROPERTIES
    INSTALL_RPATH "$ORIGIN/${_python_to_lib}" INSTALL_RPATH_USE_LINK_PATH ON)
  install(TARGETS _basrelief LIBRARY DESTINATION "${BASRELIEF_PYTHON_INSTALL_DIR}/basrelief")
  list(TRANSFORM _package_files PREPEND basrelief/)
  install(FILES ${_package_files} DESTINATION "${BASRELIEF_PYTHON_INSTALL_DIR}/basrelief")
endif()

# The tests: Debian's pytest on the module in the build tree (skipped when pytest is missing).
if(BASRELIEF_TESTS)
  execute_process(COMMAND "${Python3_EXECUTABLE}" -c "import pytest"
    RESULT_VARIABLE _no_pytest OUTPUT_QUIET ERROR_QUIET)
  if(_no_pytest)
    message(STATUS "basrelief: pytest not found for ${Python3_EXECUTABLE}; no Python tests "
      "(apt-get install python3-pytest)")
  else()
    add_test(NAME python_tests
      COMMAND "${Python3_EXECUTABLE}" -m pytest -q -p no:cacheprovider
        "${PROJECT_SOURCE_DIR}/tests/python"
      WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}")
    set_tests_properties(python_tests PROPERTIES LABELS python ENVIRONMENT
      "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};BASRELIEF_SOURCE_DIR=${PROJECT_SOURCE_DIR};BASRELIEF_DATA_DIR=${BASRELIEF_DATA_DIR}")
  endif()
  if(BASRELIEF_INSTALL)
    # The module as installed: a fresh prefix, the README's PYTHONPATH, nothing from the build.
    add_test(NAME python_installed
      COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
        -DPREFIX=${CMAKE_CURRENT_BINARY_DIR}/installed -DPYTHON=${Python3_EXECUTABLE}
        -DPACKAGE_DIR=${BASRELIEF_PYTHON_INSTALL_DIR} -DCONFIG=$<CONFIG>
        -P ${CMAKE_CURRENT_SOURCE_DIR}/test_installed.cmake)
    set_tests_properties(python_installed PROPERTIES LABELS "install;python" TIMEOUT 300)
  endif()
endif()
