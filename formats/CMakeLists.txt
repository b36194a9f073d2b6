mocap_module(mocap_formats formats DEPS mocap_core nlohmann_json::nlohmann_json mocap_opencv ZLIB::ZLIB)
