cmake_minimum_required(VERSION 3.25)
project(persona VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# dlib's landmark predictor is a template instantiated in our own code: it runs ~2x
# faster at -O3 than at -O2 (MEASURED.md). No -march=native in what ships.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O3 -g -DNDEBUG")

find_program(CCACHE ccache)
if(CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE})
endif()

set(PERSONA_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")

find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d video optflow highgui face)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(dlib REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale libswresample)
pkg_check_modules(V4L2 REQUIRED IMPORTED_TARGET libv4l2)

# Where persona finds config/default.toml and the face template when run from the
# build tree; an installed persona looks in share/persona. PERSONA_DATA_DIR overrides both.
set(PERSONA_SOURCE_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/config")
set(PERSONA_INSTALL_DATA_DIR "${CMAKE_INSTALL_PREFIX}/share/persona")

add_library(persona_warnings INTERFACE)
target_compile_options(persona_warnings INTERFACE -Wall -Wextra)
if(PERSONA_SANITIZE)
  target_compile_options(persona_warnings INTERFACE -fsanitize=${PERSONA_SANITIZE} -fno-omit-frame-pointer)
  target_link_options(persona_warnings INTERFACE -fsanitize=${PERSONA_SANITIZE})
  if(PERSONA_SANITIZE MATCHES "fuzzer")
    target_compile_options(persona_warnings INTERFACE
      -fsanitize-coverage-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/coverage.ignore)
  endif()
endif()

add_subdirectory(src)
add_subdirectory(io)
add_subdirectory(filters)
add_subdirectory(src/cli)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()

install(TARGETS persona RUNTIME DESTINATION bin)
install(DIRECTORY config/ DESTINATION share/persona)

# The README's demo: the two sample models and their inspection sheets.
set(DEMO_DIR ${CMAKE_BINARY_DIR}/demo)
add_custom_target(demo
  COMMAND ${CMAKE_COMMAND} -E make_directory ${DEMO_DIR}
  COMMAND $<TARGET_FILE:persona> build ${CMAKE_SOURCE_DIR}/samples/obama -o ${DEMO_DIR}/obama.persona
  COMMAND $<TARGET_FILE:persona> inspect ${DEMO_DIR}/obama.persona --sheet ${DEMO_DIR}/obama.png --mesh ${DEMO_DIR}/obama.obj
  COMMAND $<TARGET_FILE:persona> build ${CMAKE_SOURCE_DIR}/samples/aoc/aoc.mp4 -o ${DEMO_DIR}/aoc.persona
  COMMAND $<TARGET_FILE:persona> inspect ${DEMO_DIR}/aoc.persona --sheet ${DEMO_DIR}/aoc.png --mesh ${DEMO_DIR}/aoc.obj
  COMMAND $<TARGET_FILE:persona> run -i ${CMAKE_SOURCE_DIR}/samples/aoc/aoc.mp4
          -o ${DEMO_DIR}/aoc_drives_obama.mp4 --mode side-by-side --puppet ${DEMO_DIR}/obama.persona
          --driver-model ${DEMO_DIR}/aoc.persona --stats ${DEMO_DIR}/aoc_drives_obama.json
  COMMAND ${CMAKE_COMMAND} -E echo "demo: models, sheets, meshes and the side-by-side puppet video in ${DEMO_DIR}"
  DEPENDS persona
  USES_TERMINAL)
