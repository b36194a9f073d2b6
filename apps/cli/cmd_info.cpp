// `mocap info FILE`: what a BVH, ASF/AMC, C3D, TRC or CSV file holds.
#include <iostream>

#include "apps/cli/command.h"
#include "formats/convert.h"

namespace mocap::cli {
namespace {

Runner SetupInfo(CLI::App* app) {
  auto file = std::make_shared<std::string>();
  auto skeleton = std::make_shared<std::string>();
  app->add_option("FILE", *file, "a .bvh, .asf, .amc, .c3d, .trc or .csv file")->required();
  app->add_option("--skeleton", *skeleton, "the ASF of an AMC file (default: FILE.asf, or the only .asf beside it)");
  return [file, skeleton] {
    std::cout << DescribeFile(*file, *skeleton);
    return 0;
  };
}

const Registrar kInfo("info", "print what a motion or marker file holds: joints, channels, frames, rate, markers, gaps",
                      SetupInfo);

}  // namespace
}  // namespace mocap::cli
