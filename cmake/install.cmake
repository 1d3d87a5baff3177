# Install rules: the CLI, the public headers, libbasrelief.so, a CMake package
# (find_package(basrelief) gives basrelief::basrelief) and a pkg-config file (basrelief.pc).
# Included from the top-level CMakeLists.txt after the targets are defined.
include(CMakePackageConfigHelpers)

set(BASRELIEF_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/basrelief")

# The installed CLI finds libbasrelief.so through a RUNPATH relative to itself, so the tree works
# wherever it is installed (`cmake --install build --prefix P`) without LD_LIBRARY_PATH.
# Dependencies found outside the system's library directories keep their directories too.
file(RELATIVE_PATH _basrelief_bin_to_lib "${CMAKE_INSTALL_FULL_BINDIR}" "${CMAKE_INSTALL_FULL_LIBDIR}")
set(_basrelief_programs basrelief_cli)
if(TARGET basrelief_studio)
  list(APPEND _basrelief_programs basrelief_studio)  # started by `basrelief studio`, beside it
endif()
set_target_properties(${_basrelief_programs} PROPERTIES
  INSTALL_RPATH "$ORIGIN/${_basrelief_bin_to_lib}" INSTALL_RPATH_USE_LINK_PATH ON)
set_target_properties(basrelief PROPERTIES INSTALL_RPATH_USE_LINK_PATH ON)

install(TARGETS basrelief EXPORT basrelief-targets
  LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}"
  ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}"
  RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
install(TARGETS ${_basrelief_programs} RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
# The modules, beside libbasrelief, where it looks for them first.
install(TARGETS basrelief_exr basrelief_cv LIBRARY DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(DIRECTORY "${PROJECT_SOURCE_DIR}/include/basrelief" DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
  FILES_MATCHING PATTERN "*.h")

install(EXPORT basrelief-targets NAMESPACE basrelief:: DESTINATION "${BASRELIEF_CMAKE_DIR}")
configure_package_config_file("${CMAKE_CURRENT_LIST_DIR}/basrelief-config.cmake.in"
  "${PROJECT_BINARY_DIR}/basrelief-config.cmake" INSTALL_DESTINATION "${BASRELIEF_CMAKE_DIR}")
# 0.x: a new minor version may change the API.
write_basic_package_version_file("${PROJECT_BINARY_DIR}/basrelief-config-version.cmake"
  COMPATIBILITY SameMinorVersion)
install(FILES "${PROJECT_BINARY_DIR}/basrelief-config.cmake"
  "${PROJECT_BINARY_DIR}/basrelief-config-version.cmake" DESTINATION "${BASRELIEF_CMAKE_DIR}")

# basrelief.pc is written at install time, so that its paths name the prefix actually installed
# to (`--prefix` of cmake --install), not the one configured.
foreach(_dir LIBDIR INCLUDEDIR)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_${_dir}}")
    set(BASRELIEF_PC_${_dir} "${CMAKE_INSTALL_${_dir}}")
  else()
    set(BASRELIEF_PC_${_dir} "\${prefix}/${CMAKE_INSTALL_${_dir}}")
  endif()
endforeach()
set(BASRELIEF_PC_PREFIX "@CMAKE_INSTALL_PREFIX@")  # filled in by the second pass below
configure_file("${CMAKE_CURRENT_LIST_DIR}/basrelief.pc.in" "${PROJECT_BINARY_DIR}/basrelief.pc.in" @ONLY)
install(CODE "configure_file(\"${PROJECT_BINARY_DIR}/basrelief.pc.in\"
  \"${PROJECT_BINARY_DIR}/basrelief.pc\" @ONLY)")
install(FILES "${PROJECT_BINARY_DIR}/basrelief.pc" DESTINATION "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
