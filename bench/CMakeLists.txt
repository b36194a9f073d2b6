# Each bench/*.cpp is a Google Benchmark program comparing our code with the obvious
# alternative in the same run. Not part of the test run: `ninja -C build bench` builds them.
file(GLOB _bench CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_custom_target(bench)
foreach(f ${_bench})
  get_filename_component(n ${f} NAME_WE)
  add_executable(${n} EXCLUDE_FROM_ALL ${f})
  target_link_libraries(${n} PRIVATE mocap_pipeline benchmark::benchmark)
  target_compile_options(${n} PRIVATE -Wall -Wextra -Wno-unused-parameter -Wno-restrict)
  add_dependencies(bench ${n})
endforeach()
