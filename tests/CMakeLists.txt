# Catch2 suites, one executable per area; every TEST_CASE becomes a ctest test.
# Tags become ctest labels through the test names: [integration] tests use samples/,
# [v4l2] tests need real V4L2 devices (run inside ../shared/tools/v4l2vm from .ci/run).
find_package(Catch2 REQUIRED)
include(Catch)

set(PERSONA_TEST_DEFS
  PERSONA_SAMPLES_DIR="${CMAKE_SOURCE_DIR}/samples"
  PERSONA_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  PERSONA_EXE="$<TARGET_FILE:persona>")

file(GLOB CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/test_*.cpp)
add_executable(test_core ${CORE_TESTS})
target_link_libraries(test_core PRIVATE persona_core persona_io Catch2::Catch2WithMain
                                        persona_warnings)
target_compile_definitions(test_core PRIVATE ${PERSONA_TEST_DEFS})
add_dependencies(test_core persona)
catch_discover_tests(test_core)

# io and the flow graph: the pipeline with synthetic stages, `persona run` end to end.
file(GLOB IO_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/io/test_*.cpp)
add_executable(test_io ${IO_TESTS})
target_include_directories(test_io PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(test_io PRIVATE persona_io persona_filters Catch2::Catch2WithMain
                                      persona_warnings)
target_compile_definitions(test_io PRIVATE ${PERSONA_TEST_DEFS})
add_dependencies(test_io persona)
catch_discover_tests(test_io)
