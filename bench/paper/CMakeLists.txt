# The paper report (`make paper`): Section 5 of the paper measured through the public library.
add_executable(basrelief_paper main.cpp measure.cpp methods.cpp markdown.cpp environment.cpp)
target_link_libraries(basrelief_paper PRIVATE basrelief nlohmann_json::nlohmann_json)
target_include_directories(basrelief_paper PRIVATE ${PROJECT_SOURCE_DIR}/app)
target_compile_definitions(basrelief_paper PRIVATE
  BASRELIEF_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  BASRELIEF_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BASRELIEF_VERSION="${PROJECT_VERSION}")
# Only for the version numbers of the libraries the library keeps private (environment.cpp).
target_include_directories(basrelief_paper PRIVATE ${OpenCV_INCLUDE_DIRS})
target_include_directories(basrelief_paper SYSTEM PRIVATE
  $<TARGET_PROPERTY:CGAL::CGAL,INTERFACE_INCLUDE_DIRECTORIES>
  $<TARGET_PROPERTY:embree,INTERFACE_INCLUDE_DIRECTORIES>
  $<TARGET_PROPERTY:OpenEXR::OpenEXR,INTERFACE_INCLUDE_DIRECTORIES>)
