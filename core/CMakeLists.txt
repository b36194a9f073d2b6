mocap_module(mocap_core core DEPS Eigen3::Eigen Threads::Threads)
