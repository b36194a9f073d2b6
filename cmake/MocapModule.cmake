# mocap_module(NAME folder DEPS ...): a static library from every .cpp in the folder.
# Sources are globbed so that a new file in a module needs no edit here. A module
# with headers only becomes an interface library.
function(mocap_module name dir)
  cmake_parse_arguments(M "" "" "DEPS" ${ARGN})
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  if(_src)
    add_library(${name} STATIC ${_src})
    target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
    target_link_libraries(${name} PUBLIC ${M_DEPS})
    target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-restrict)
    mocap_precompile(${name})
  else()
    add_library(${name} INTERFACE)
    target_include_directories(${name} INTERFACE ${PROJECT_SOURCE_DIR})
    target_link_libraries(${name} INTERFACE ${M_DEPS})
  endif()
endfunction()

# mocap_precompile(TARGET [HEADER ...]): precompile the system headers every file of
# TARGET parses (Eigen and the standard library, plus HEADERs) once per target instead
# of once per file. Only headers from outside the project go in, so editing the
# project never rebuilds a precompiled header. MOCAP_PCH=OFF turns it off.
function(mocap_precompile target)
  if(MOCAP_PCH)
    target_precompile_headers(${target} PRIVATE
      <algorithm> <cmath> <filesystem> <map> <memory> <string> <vector>
      <Eigen/Core> <Eigen/Geometry> ${ARGN})
    # GCC 12 loses the system-header status of code inlined from a precompiled header
    # and then reports its known false positives on std::string concatenation
    # (-Wstringop-overflow / -Warray-bounds in char_traits.h, GCC bug 105651); without
    # the precompiled header the same code compiles clean. Real out-of-bounds accesses
    # are the sanitizer build's to catch.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -Wno-stringop-overflow -Wno-array-bounds)
    endif()
  endif()
endfunction()
