# OpenCV (ArUco dictionaries) and AprilTag (tag families): the bits of rendered boards.
# AprilTag through pkg-config here: its CMake export set may be loaded once per project.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MOCAP_APRILTAG REQUIRED IMPORTED_TARGET apriltag)
mocap_module(mocap_synth data-synth DEPS mocap_formats mocap_core mocap_opencv PkgConfig::MOCAP_APRILTAG)
