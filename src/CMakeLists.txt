# persona_core: pure computation (canonical frame, models, geometry, maths, model
# building, configuration). No FFmpeg, no V4L2, no flow graph.
file(GLOB_RECURSE CORE_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/*/*.cpp)
list(FILTER CORE_SOURCES EXCLUDE REGEX "/src/cli/")
add_library(persona_core STATIC ${CORE_SOURCES})
# ROF's and the flow refinement's per-frame kernels take square roots in their inner loops;
# without errno they vectorise.
set_source_files_properties(math/rof.cpp flow/variational_refinement.cpp PROPERTIES
  COMPILE_OPTIONS -fno-math-errno)
target_include_directories(persona_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(persona_core PRIVATE
  PERSONA_SOURCE_DATA_DIR="${PERSONA_SOURCE_DATA_DIR}"
  PERSONA_INSTALL_DATA_DIR="${PERSONA_INSTALL_DATA_DIR}")
target_link_libraries(persona_core
  PUBLIC ${OpenCV_LIBS} Eigen3::Eigen TBB::tbb dlib::dlib tomlplusplus::tomlplusplus
         nlohmann_json::nlohmann_json
  PRIVATE persona_warnings)
