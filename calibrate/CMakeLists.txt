find_package(apriltag REQUIRED CONFIG PATHS /usr/share/apriltag/cmake)
mocap_module(mocap_calibrate calibrate DEPS mocap_formats mocap_core mocap_ceres mocap_opencv apriltag::apriltag)
