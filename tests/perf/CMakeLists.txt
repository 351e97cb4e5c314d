# Google Benchmark of the per-frame kernels (perf_kernels.cpp). Not a test: run it by hand;
# ctest only checks that every benchmark runs (a few milliseconds each).
find_package(benchmark REQUIRED)
add_executable(perf_kernels perf_kernels.cpp)
target_link_libraries(perf_kernels PRIVATE persona_core persona_io persona_filters
                                           benchmark::benchmark persona_warnings)
target_compile_definitions(perf_kernels PRIVATE ${PERSONA_TEST_DEFS})
add_test(NAME "perf_kernels: every benchmark runs"
  COMMAND perf_kernels --benchmark_min_time=0.001)
set_tests_properties("perf_kernels: every benchmark runs" PROPERTIES LABELS perf)
