pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(V4L2 REQUIRED IMPORTED_TARGET libv4l2)
mocap_module(mocap_capture capture DEPS mocap_synth mocap_formats mocap_core PkgConfig::ARAVIS PkgConfig::V4L2)
