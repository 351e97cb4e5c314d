# persona_filters: the per-frame stages and the flow graph that strings them together.
file(GLOB_RECURSE FILTER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(persona_filters STATIC ${FILTER_SOURCES})
target_include_directories(persona_filters PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(persona_filters PUBLIC persona_core TBB::tbb PRIVATE persona_warnings)
