# persona_filters: the per-frame stages and the flow graph that strings them together.
file(GLOB_RECURSE FILTER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(FILTER_SOURCES)
  add_library(persona_filters STATIC ${FILTER_SOURCES})
else()
  add_library(persona_filters INTERFACE)
endif()
target_include_directories(persona_filters INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(persona_filters INTERFACE persona_core TBB::tbb)
