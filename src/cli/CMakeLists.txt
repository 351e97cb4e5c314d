# The persona executable: one file per command; the only place that ties core,
# filters and io together.
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(persona ${CLI_SOURCES})
target_compile_definitions(persona PRIVATE PERSONA_VERSION="${PROJECT_VERSION}")
target_link_libraries(persona PRIVATE persona_core persona_io persona_filters CLI11::CLI11
                                      persona_warnings ${CMAKE_DL_LIBS})
