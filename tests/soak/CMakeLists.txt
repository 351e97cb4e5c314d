# The soak run (issue 7): persona_soak drives the composite stages of `persona run` (compiled in
# from src/cli/puppet_stages.cpp, with the Ctrl-C flag it polls) with a synthetic 30 fps live
# source. ctest label "soak", left out of the main run (-LE soak) and run by .ci/soak;
# PERSONA_SOAK_SECONDS sets its length.
add_executable(persona_soak soak.cpp ${CMAKE_SOURCE_DIR}/src/cli/puppet_stages.cpp
                            ${CMAKE_SOURCE_DIR}/src/cli/interrupt.cpp)
target_link_libraries(persona_soak PRIVATE persona_core persona_io persona_filters CLI11::CLI11
                                           persona_warnings)
add_test(NAME soak
  COMMAND persona_soak --puppet ${TEST_MODELS_DIR}/obama.persona
          --driver-model ${TEST_MODELS_DIR}/aoc.persona --clip ${CMAKE_SOURCE_DIR}/samples/aoc/aoc.mp4
          --json ${CMAKE_CURRENT_BINARY_DIR}/soak.json)
set_tests_properties(soak PROPERTIES FIXTURES_REQUIRED sample_models LABELS soak TIMEOUT 86400)
