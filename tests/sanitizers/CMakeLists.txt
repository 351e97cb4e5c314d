# ThreadSanitizer in CI (issue 7): the flow graph's tests (tests/io/test_pipeline.cpp) built
# from the few sources they need, so a TSan build costs seconds instead of a whole persona
# build. `.ci/sanitizers tsan-run` builds everything under TSan for the `persona run` tests.
if(PERSONA_SANITIZE MATCHES "thread")
  add_executable(test_pipeline_tsan ${CMAKE_SOURCE_DIR}/tests/io/test_pipeline.cpp
                                    ${CMAKE_SOURCE_DIR}/filters/pipeline.cpp
                                    ${CMAKE_SOURCE_DIR}/filters/run_stats.cpp tbb_tsan.cpp)
  # oneTBB's headers report their hand-offs to tbb_tsan.cpp (see there).
  target_compile_definitions(test_pipeline_tsan PRIVATE TBB_USE_PROFILING_TOOLS=2)
  target_include_directories(test_pipeline_tsan PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(test_pipeline_tsan PRIVATE TBB::tbb opencv_core nlohmann_json::nlohmann_json
                                                   Catch2::Catch2WithMain persona_warnings)
  catch_discover_tests(test_pipeline_tsan TEST_PREFIX "tsan: ")
endif()
