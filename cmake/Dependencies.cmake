# Every third-party dependency is found here, from Debian's packages.
# Headers of large libraries are marked SYSTEM so that their warnings do not drown ours.
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 QUIET CONFIG)
if(NOT CLI11_FOUND)
  find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
  add_library(CLI11::CLI11 INTERFACE IMPORTED)
  set_target_properties(CLI11::CLI11 PROPERTIES INTERFACE_INCLUDE_DIRECTORIES ${CLI11_INCLUDE_DIR})
endif()
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d aruco)
find_package(Ceres 2 REQUIRED)
find_package(TBB QUIET)
find_package(ZLIB REQUIRED)  # CRC-32 of PNG chunks, checked before a frame is decoded
find_package(PkgConfig REQUIRED)

# OpenCV as an imported interface target with SYSTEM includes.
add_library(mocap_opencv INTERFACE)
target_include_directories(mocap_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(mocap_opencv INTERFACE ${OpenCV_LIBS})

add_library(mocap_ceres INTERFACE)
get_target_property(_ceres_inc Ceres::ceres INTERFACE_INCLUDE_DIRECTORIES)
if(_ceres_inc)
  target_include_directories(mocap_ceres SYSTEM INTERFACE ${_ceres_inc})
endif()
target_link_libraries(mocap_ceres INTERFACE Ceres::ceres)

if(MOCAP_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(MOCAP_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
