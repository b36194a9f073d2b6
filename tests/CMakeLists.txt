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

# Filters of tests that run as one ctest entry of their own, and are left out of the
# entries discovered one per test:
#   SERIAL: tests that must run alone (they time real network traffic): RUN_SERIAL.
#   LONG:   long runs, labelled `long`; scripts/test.sh leaves them out unless
#           MOCAP_LONG_TESTS=1. DISABLED_ tests named here run too.
#   HEAVY:  accuracy runs over whole synthetic takes or many rendered views, labelled
#           `heavy`; they run in the Release stage, and the sanitizer stage leaves them
#           out (the code they run is exercised there by the shorter tests: the board
#           renderer and detectors by BoardDetect.Chessboard, for one).
function(mocap_test_suite module)
  cmake_parse_arguments(T "" "SERIAL;LONG;HEAVY" "DEPS" ${ARGN})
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
  mocap_precompile(${_name} <gtest/gtest.h>)
  if(MOCAP_UNITY)
    set_target_properties(${_name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 6)
  endif()

  set(_own "")
  foreach(_kind SERIAL LONG HEAVY)
    if(T_${_kind})
      list(APPEND _own ${T_${_kind}})
    endif()
  endforeach()
  if(_own)
    string(JOIN ":" _exclude ${_own})
    gtest_discover_tests(${_name} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${_exclude}"
                         PROPERTIES LABELS ${module})
  else()
    gtest_discover_tests(${_name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module})
  endif()
  if(T_SERIAL)
    add_test(NAME ${module}_serial COMMAND ${_name} --gtest_filter=${T_SERIAL})
    set_tests_properties(${module}_serial PROPERTIES RUN_SERIAL TRUE LABELS ${module})
  endif()
  if(T_LONG)
    add_test(NAME ${module}_long COMMAND ${_name} --gtest_also_run_disabled_tests
             --gtest_filter=${T_LONG})
    set_tests_properties(${module}_long PROPERTIES LABELS "${module};long")
  endif()
  if(T_HEAVY)
    add_test(NAME ${module}_heavy COMMAND ${_name} --gtest_filter=${T_HEAVY})
    set_tests_properties(${module}_heavy PROPERTIES LABELS "${module};heavy")
  endif()
endfunction()

mocap_test_suite(core DEPS mocap_core mocap_ceres)
mocap_test_suite(formats DEPS mocap_formats)
mocap_test_suite(data-synth DEPS mocap_synth)
mocap_test_suite(capture DEPS mocap_capture mocap_synth mocap_pipeline SERIAL FakeGigE.*)  # pipeline: the live tests
mocap_test_suite(calibrate DEPS mocap_calibrate mocap_synth LONG WandCalibration.DISABLED_Studio8Full
  HEAVY BoardIntrinsics.*:BoardDetect.Charuco:BoardDetect.AprilGrid:BoardDetect.FisheyeCharucoAndAprilGrid:RigBoards.Rendered*)
mocap_test_suite(reconstruct DEPS mocap_reconstruct mocap_synth mocap_retarget LONG RealMotionLong.* HEAVY RealMotion.*)
mocap_test_suite(retarget DEPS mocap_retarget mocap_synth LONG CmuTake.DISABLED_Trial01Full
  HEAVY Subject.RecoversBoneLengthsAndJointAnglesFromTheRangeOfMotion:CmuTake.Trial01ExcerptLabelsAndSolvesLegsAndWrists)
mocap_test_suite(e2e DEPS mocap_pipeline HEAVY Cli.ReconstructWithACalibratedSubject)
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
