# Fuzzing (issue 7). The body of each target (fuzz_inputs.cpp) is shared by two programs:
#  - test_fuzz_corpus (every build, in ctest): replays the seed corpus and every crash the
#    fuzzers found (regressions/) through the same code, so a fixed crash stays fixed;
#  - fuzz_<target> (libFuzzer, only in a clang build whose PERSONA_SANITIZE names
#    fuzzer-no-link, e.g. address,undefined,fuzzer-no-link; run by .ci/fuzz).
add_library(persona_fuzz_inputs STATIC fuzz_inputs.cpp)
target_link_libraries(persona_fuzz_inputs PUBLIC persona_io PRIVATE persona_warnings)

add_executable(test_fuzz_corpus test_fuzz_corpus.cpp)
target_link_libraries(test_fuzz_corpus PRIVATE persona_fuzz_inputs Catch2::Catch2WithMain
                                               persona_warnings)
target_compile_definitions(test_fuzz_corpus PRIVATE
  PERSONA_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
catch_discover_tests(test_fuzz_corpus)

# The per-frame target: the composite stages of `persona run` (compiled in from
# src/cli/puppet_stages.cpp) with the main build's sample models (a sanitizer build reads
# those of build/, which the main ctest run makes first).
if(PERSONA_SANITIZE)
  set(FUZZ_MODELS_DIR ${CMAKE_SOURCE_DIR}/build/tests/models)
else()
  set(FUZZ_MODELS_DIR ${TEST_MODELS_DIR})
endif()
add_library(persona_fuzz_frame STATIC frame_input.cpp ${CMAKE_SOURCE_DIR}/src/cli/puppet_stages.cpp
                                      ${CMAKE_SOURCE_DIR}/src/cli/interrupt.cpp)
target_include_directories(persona_fuzz_frame PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(persona_fuzz_frame PUBLIC persona_core persona_io persona_filters
                                         PRIVATE persona_warnings)
target_compile_definitions(persona_fuzz_frame PRIVATE PERSONA_FUZZ_MODELS_DIR="${FUZZ_MODELS_DIR}")

add_executable(test_fuzz_frame test_fuzz_frame.cpp)
target_link_libraries(test_fuzz_frame PRIVATE persona_fuzz_frame Catch2::Catch2WithMain
                                              persona_warnings)
target_compile_definitions(test_fuzz_frame PRIVATE PERSONA_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
catch_discover_tests(test_fuzz_frame PROPERTIES FIXTURES_REQUIRED sample_models LABELS integration)

add_executable(fuzz_make_frame_corpus make_frame_corpus.cpp)
target_link_libraries(fuzz_make_frame_corpus PRIVATE persona_fuzz_frame persona_warnings)

if(PERSONA_SANITIZE MATCHES "fuzzer")
  foreach(target model_file config media)
    add_executable(fuzz_${target} fuzz_${target}.cpp)
    target_link_libraries(fuzz_${target} PRIVATE persona_fuzz_inputs persona_warnings)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_executable(fuzz_frame fuzz_frame.cpp)
  target_link_libraries(fuzz_frame PRIVATE persona_fuzz_frame persona_warnings)
  target_link_options(fuzz_frame PRIVATE -fsanitize=fuzzer)
  # Writes the tiny valid model of corpus/model_file/ (see make_seed_model.cpp).
  add_executable(fuzz_make_seed_model make_seed_model.cpp)
  target_link_libraries(fuzz_make_seed_model PRIVATE persona_io persona_warnings)
endif()
