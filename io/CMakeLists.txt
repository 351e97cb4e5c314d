# persona_io: FFmpeg media, V4L2 devices, image collections, model files.
file(GLOB_RECURSE IO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(persona_io STATIC ${IO_SOURCES})
target_include_directories(persona_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(persona_io
  PUBLIC persona_core PkgConfig::FFMPEG PkgConfig::V4L2 ZLIB::ZLIB Threads::Threads
  PRIVATE persona_warnings)
