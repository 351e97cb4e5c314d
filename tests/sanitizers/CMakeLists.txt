# ThreadSanitizer (issue 7). Every target of a TSan build gets oneTBB's hand-off announcements
# turned into TSan's acquire/release (tbb_tsan.cpp). In CI: the flow graph's tests
# (tests/io/test_pipeline.cpp) built from the few sources they need, so a TSan build costs
# seconds instead of a whole persona build; `.ci/sanitizers tsan-run` builds everything under
# TSan for the `persona run` tests.
if(PERSONA_SANITIZE MATCHES "thread")
  target_compile_definitions(persona_warnings INTERFACE TBB_USE_PROFILING_TOOLS=2)
  target_sources(persona_warnings INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/tbb_tsan.cpp)
  add_executable(test_pipeline_tsan ${CMAKE_SOURCE_DIR}/tests/io/test_pipeline.cpp
                                    ${CMAKE_SOURCE_DIR}/filters/pipeline.cpp
                                    ${CMAKE_SOURCE_DIR}/filters/run_stats.cpp)
  target_include_directories(test_pipeline_tsan PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(test_pipeline_tsan PRIVATE TBB::tbb opencv_core nlohmann_json::nlohmann_json
                                                   Catch2::Catch2WithMain persona_warnings)
  catch_discover_tests(test_pipeline_tsan TEST_PREFIX "tsan: ")
endif()
