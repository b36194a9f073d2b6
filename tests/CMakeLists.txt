# One GoogleTest binary per module: tests/<module>/*.cpp. Conformance tests find the
# public sample files through MOCAP_SHARED_DATA (default ../shared/data beside the
# project) and skip, saying so, when it is absent.
include(GoogleTest)
set(MOCAP_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Public sample data folder")

add_library(mocap_testing INTERFACE)
target_include_directories(mocap_testing INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(mocap_testing INTERFACE
  MOCAP_SHARED_DATA="${MOCAP_SHARED_DATA}"
  MOCAP_TEST_BINARY_DIR="${CMAKE_CURRENT_BINARY_DIR}"
  MOCAP_CLI="$<TARGET_FILE:mocap>")

# SERIAL: a gtest filter of tests that must run alone (they time real network traffic):
# they become one ctest entry with RUN_SERIAL, and are left out of the parallel set.
# LONG: a gtest filter of long runs: one ctest entry labelled `long` (left out of the
# default run by scripts/test.sh), and left out of the other entries.
function(mocap_test_suite module)
  cmake_parse_arguments(T "" "SERIAL;LONG" "DEPS" ${ARGN})
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
  if(NOT _src)
    return()
  endif()
  set(_name mocap_${module}_tests)
  string(REPLACE "-" "_" _name ${_name})
  add_executable(${_name} ${_src})
  target_link_libraries(${_name} PRIVATE ${T_DEPS} mocap_testing GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_options(${_name} PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-restrict)
  add_dependencies(${_name} mocap)
  if(T_LONG)
    gtest_discover_tests(${_name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${T_LONG}"
                         PROPERTIES LABELS ${module})
    add_test(NAME ${module}_long COMMAND ${_name} --gtest_filter=${T_LONG})
    set_tests_properties(${module}_long PROPERTIES LABELS "${module};long")
  elseif(T_SERIAL)
    gtest_discover_tests(${_name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${T_SERIAL}"
                         PROPERTIES LABELS ${module})
    add_test(NAME ${module}_serial COMMAND ${_name} --gtest_filter=${T_SERIAL})
    set_tests_properties(${module}_serial PROPERTIES RUN_SERIAL TRUE LABELS ${module})
  else()
    gtest_discover_tests(${_name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module})
  endif()
endfunction()

mocap_test_suite(core DEPS mocap_core mocap_ceres)
mocap_test_suite(formats DEPS mocap_formats)
mocap_test_suite(data-synth DEPS mocap_synth)
mocap_test_suite(capture DEPS mocap_capture mocap_synth mocap_pipeline SERIAL FakeGigE.*)  # pipeline: the live tests
mocap_test_suite(calibrate DEPS mocap_calibrate mocap_synth)
mocap_test_suite(reconstruct DEPS mocap_reconstruct mocap_synth LONG RealMotionLong.*)
mocap_test_suite(retarget DEPS mocap_retarget mocap_synth)
mocap_test_suite(e2e DEPS mocap_pipeline)
if(TARGET PkgConfig::HTTPLIB)
  mocap_test_suite(viewer DEPS mocap_pipeline PkgConfig::HTTPLIB)  # viewer server, HTML reports
endif()
add_subdirectory(viewer)  # the browser test of `mocap view`

if(MOCAP_FUZZ)
  file(GLOB _fuzz CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/*.cpp)
  foreach(f ${_fuzz})
    get_filename_component(n ${f} NAME_WE)
    add_executable(${n} ${f})
    target_link_libraries(${n} PRIVATE mocap_formats -fsanitize=fuzzer)
  endforeach()
endif()
