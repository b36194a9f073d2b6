# Top-level build: one static library per module, dependencies pointing one way
#   core <- formats <- data-synth / capture / calibrate <- reconstruct <- retarget <- apps
cmake_minimum_required(VERSION 3.22)
project(mocap VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(MOCAP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(MOCAP_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(MOCAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(MOCAP_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(MOCAP_PCH "Precompile the heavy system headers of each target" ON)
# Test binaries are compiled six files per translation unit: their files share most
# headers and template instantiations (GoogleTest, Eigen). Their file-local names are
# kept unique for it. (The CLI is not: its files' file-local helpers share names with
# the pipeline library's, and a unity build would let overload resolution pick either.)
option(MOCAP_UNITY "Unity-build the test binaries and the mocap binary" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  # Precompiled headers are cached only with these sloppiness settings.
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env
      CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
      ${CCACHE_PROGRAM})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Dependencies)
include(MocapModule)

if(MOCAP_SANITIZE)
  # UndefinedBehaviorSanitizer without its null, alignment, vptr and pointer-overflow
  # checks: those four instrument every Eigen reference and nearly double the compile
  # time of the autodiff files (functional.cpp 56 s -> 31 s at -O1), while AddressSanitizer
  # already stops at the null or wild dereference they would guard. Integer overflow,
  # shifts, bounds, float casts, bool/enum loads and missing returns stay checked.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize=null,alignment,vptr,pointer-overflow
                      -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(MOCAP_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(core)
add_subdirectory(formats)
add_subdirectory(data-synth)
add_subdirectory(capture)
add_subdirectory(calibrate)
add_subdirectory(reconstruct)
add_subdirectory(retarget)
add_subdirectory(apps)
include(Viewer)  # the viewer page (npm build) and cpp-httplib for `mocap view`

if(MOCAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MOCAP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
