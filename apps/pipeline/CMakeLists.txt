# Included from apps/CMakeLists.txt: what mocap_pipeline needs beyond the modules.
# liblo (Debian: liblo-dev) streams the live pipeline's labelled markers over OSC.
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)
target_link_libraries(mocap_pipeline PUBLIC PkgConfig::LIBLO)
