# The viewer: cpp-httplib for `mocap view`'s server, and the page (viewer/) bundled
# with esbuild from npm at build time into <build>/apps/viewer, beside the binary.
# Without node/npm the rest builds and `mocap view` says the page was not built;
# without cpp-httplib `mocap view` says the server was not built.

pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET GLOBAL cpp-httplib)
if(HTTPLIB_FOUND)
  target_link_libraries(mocap_pipeline PRIVATE PkgConfig::HTTPLIB)
  set_source_files_properties(${PROJECT_SOURCE_DIR}/apps/pipeline/viewer_server.cpp
    DIRECTORY ${PROJECT_SOURCE_DIR}/apps
    PROPERTIES COMPILE_DEFINITIONS MOCAP_HAVE_HTTPLIB=1)
else()
  message(WARNING "cpp-httplib not found (libcpp-httplib-dev): `mocap view` will not serve")
endif()

set(MOCAP_VIEWER_SRC ${PROJECT_SOURCE_DIR}/viewer)
set(MOCAP_VIEWER_OUT ${CMAKE_BINARY_DIR}/apps/viewer)
find_program(MOCAP_NODE node)
find_program(MOCAP_NPM npm)
if(MOCAP_NODE AND MOCAP_NPM)
  # npm ci only when the lock file changed since node_modules was installed (npm writes
  # node_modules/.package-lock.json), so a built tree needs no network.
  set(_stamp ${MOCAP_VIEWER_SRC}/node_modules/.package-lock.json)
  add_custom_command(OUTPUT ${_stamp}
    COMMAND ${MOCAP_NPM} ci --no-audit --no-fund --loglevel=error
    WORKING_DIRECTORY ${MOCAP_VIEWER_SRC}
    DEPENDS ${MOCAP_VIEWER_SRC}/package.json ${MOCAP_VIEWER_SRC}/package-lock.json
    COMMENT "viewer: npm ci")
  file(GLOB _viewer_src CONFIGURE_DEPENDS ${MOCAP_VIEWER_SRC}/src/*)
  add_custom_command(OUTPUT ${MOCAP_VIEWER_OUT}/viewer.js ${MOCAP_VIEWER_OUT}/index.html
    COMMAND ${MOCAP_NODE} ${MOCAP_VIEWER_SRC}/build.mjs ${MOCAP_VIEWER_OUT}
    WORKING_DIRECTORY ${MOCAP_VIEWER_SRC}
    DEPENDS ${_stamp} ${_viewer_src} ${MOCAP_VIEWER_SRC}/build.mjs
    COMMENT "viewer: bundling the page")
  add_custom_target(mocap_viewer_page ALL DEPENDS ${MOCAP_VIEWER_OUT}/viewer.js)
  add_dependencies(mocap mocap_viewer_page)
  install(DIRECTORY ${MOCAP_VIEWER_OUT}/ DESTINATION share/mocap/viewer)
  set(MOCAP_VIEWER_PAGE_BUILT ON)
else()
  message(WARNING "node/npm not found: the viewer page is not built (`mocap view` will say so)")
  set(MOCAP_VIEWER_PAGE_BUILT OFF)
endif()
