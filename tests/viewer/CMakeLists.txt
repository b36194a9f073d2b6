# The viewer's browser test: Node drives Debian's Chromium (playwright-core from
# viewer/node_modules) against `mocap view` on the demo's output. ctest reports it as
# skipped when Chromium or playwright-core is missing.
if(MOCAP_NODE AND MOCAP_VIEWER_PAGE_BUILT)
  add_test(NAME viewer_browser
    COMMAND ${MOCAP_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/viewer_test.mjs
            --mocap $<TARGET_FILE:mocap> --work ${CMAKE_CURRENT_BINARY_DIR}/work)
  set_tests_properties(viewer_browser PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS viewer)
endif()
