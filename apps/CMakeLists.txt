# apps/pipeline: the whole-pipeline library (demo, eval) that the CLI and tests share.
# apps/cli: the `mocap` binary, one file per subcommand group, each registering itself.
file(GLOB _pipeline_src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/pipeline/*.cpp)
add_library(mocap_pipeline STATIC ${_pipeline_src})
target_include_directories(mocap_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mocap_pipeline PUBLIC mocap_retarget mocap_reconstruct mocap_calibrate
                      mocap_capture mocap_synth mocap_formats mocap_core)
target_compile_options(mocap_pipeline PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-restrict)
include(${CMAKE_CURRENT_SOURCE_DIR}/pipeline/CMakeLists.txt)  # liblo for the live pipeline
mocap_precompile(mocap_pipeline)

file(GLOB _cli_src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
add_executable(mocap ${_cli_src})
target_link_libraries(mocap PRIVATE mocap_pipeline CLI11::CLI11)
target_compile_options(mocap PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-restrict)
mocap_precompile(mocap <CLI/CLI.hpp>)  # CLI11 is header-only and the heaviest parse here
if(MOCAP_UNITY)
  # Four subcommand files per compile: they instantiate the same CLI11 and JSON templates.
  set_target_properties(mocap PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 4)
endif()
install(TARGETS mocap RUNTIME DESTINATION bin)
