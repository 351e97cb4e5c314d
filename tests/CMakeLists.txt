# Catch2 suites, one executable per area; every TEST_CASE becomes a ctest test.
# Tags become ctest labels through the test names: [integration] tests use samples/,
# [v4l2] tests need real V4L2 devices (run inside ../shared/tools/v4l2vm from .ci/run).
find_package(Catch2 REQUIRED)
include(Catch)

set(PERSONA_TEST_DEFS
  PERSONA_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  PERSONA_SAMPLES_DIR="${CMAKE_SOURCE_DIR}/samples"
  PERSONA_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  PERSONA_EXE="$<TARGET_FILE:persona>")

file(GLOB CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/test_*.cpp)
add_executable(test_core ${CORE_TESTS})
target_link_libraries(test_core PRIVATE persona_core persona_io persona_filters Catch2::Catch2WithMain
                                        persona_warnings)
target_compile_definitions(test_core PRIVATE ${PERSONA_TEST_DEFS})
add_dependencies(test_core persona)
catch_discover_tests(test_core)

# Integration: the sample models are built once, as fixtures, by the real command.
set(TEST_MODELS_DIR ${CMAKE_CURRENT_BINARY_DIR}/models)
file(MAKE_DIRECTORY ${TEST_MODELS_DIR})
add_test(NAME build_obama_model
  COMMAND persona build ${CMAKE_SOURCE_DIR}/samples/obama -o ${TEST_MODELS_DIR}/obama.persona --timings)
add_test(NAME build_aoc_model
  COMMAND persona build ${CMAKE_SOURCE_DIR}/samples/aoc/aoc.mp4 -o ${TEST_MODELS_DIR}/aoc.persona --timings)
# Self-reenactment needs an Obama model that has not seen the clip it re-enacts.
add_test(NAME build_obama_heldout_model
  COMMAND persona build ${CMAKE_SOURCE_DIR}/samples/obama/clip01.mp4 ${CMAKE_SOURCE_DIR}/samples/obama/clip02.mp4
          ${CMAKE_SOURCE_DIR}/samples/obama/clip04.mp4 ${CMAKE_SOURCE_DIR}/samples/obama/clip05.mp4
          ${CMAKE_SOURCE_DIR}/samples/obama/clip12.mp4 ${CMAKE_SOURCE_DIR}/samples/obama/clip20.mp4
          ${CMAKE_SOURCE_DIR}/samples/obama/clip27.mp4 ${CMAKE_SOURCE_DIR}/samples/obama/clip39.mp4
          -o ${TEST_MODELS_DIR}/obama_without_clip03.persona)
set_tests_properties(build_obama_model build_aoc_model build_obama_heldout_model PROPERTIES
  FIXTURES_SETUP sample_models LABELS integration)

file(GLOB INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_*.cpp)
add_executable(test_integration ${INTEGRATION_TESTS})
target_link_libraries(test_integration PRIVATE persona_core persona_io persona_filters Catch2::Catch2WithMain
                                               persona_warnings)
target_compile_definitions(test_integration PRIVATE ${PERSONA_TEST_DEFS}
  PERSONA_TEST_MODELS_DIR="${TEST_MODELS_DIR}")
add_dependencies(test_integration persona)
catch_discover_tests(test_integration PROPERTIES FIXTURES_REQUIRED sample_models LABELS integration)

# io and the flow graph: the pipeline with synthetic stages, `persona run` end to end.
file(GLOB IO_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/io/test_*.cpp)
add_executable(test_io ${IO_TESTS})
target_include_directories(test_io PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(test_io PRIVATE persona_io persona_filters Catch2::Catch2WithMain
                                      persona_warnings)
target_compile_definitions(test_io PRIVATE ${PERSONA_TEST_DEFS})
add_dependencies(test_io persona)
catch_discover_tests(test_io)

# Real V4L2 devices: test_v4l2 runs once inside ../shared/tools/v4l2vm's qemu guest (one boot
# for all [v4l2] cases; skipped, exit 77, where the tool is absent).
file(GLOB V4L2_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/v4l2/test_*.cpp)
add_executable(test_v4l2 ${V4L2_TESTS})
target_include_directories(test_v4l2 PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(test_v4l2 PRIVATE persona_io Catch2::Catch2WithMain persona_warnings)
target_compile_definitions(test_v4l2 PRIVATE ${PERSONA_TEST_DEFS}
  PERSONA_TEST_MODELS_DIR="${TEST_MODELS_DIR}")
add_dependencies(test_v4l2 persona)
add_test(NAME v4l2_guest
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/v4l2/run_in_guest.sh ${CMAKE_SOURCE_DIR}
          $<TARGET_FILE:test_v4l2> [v4l2])
set_tests_properties(v4l2_guest PROPERTIES LABELS v4l2 SKIP_RETURN_CODE 77 TIMEOUT 900)
# The puppet on a camera: two models loaded and a third built in the emulated machine, ~20 min
# of it, so its own label (v4l2_puppet), left out of the README's test command and run by
# .ci/v4l2-puppet.
add_test(NAME v4l2_puppet_guest
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/v4l2/run_in_guest.sh ${CMAKE_SOURCE_DIR}
          $<TARGET_FILE:test_v4l2> [v4l2_puppet])
set_tests_properties(v4l2_puppet_guest PROPERTIES LABELS v4l2_puppet SKIP_RETURN_CODE 77
                                                  TIMEOUT 2400 FIXTURES_REQUIRED sample_models)

# Fuzz targets and their corpus replay, the soak run of the live puppet graph, the small
# ThreadSanitizer build (issue 7); the kernels' benchmarks.
add_subdirectory(fuzz)
add_subdirectory(soak)
add_subdirectory(sanitizers)
add_subdirectory(perf)
