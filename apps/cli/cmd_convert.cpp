// `mocap convert IN OUT`: between BVH, ASF+AMC, C3D, TRC and CSV by extension.
#include <iostream>

#include "apps/cli/command.h"
#include "core/error.h"
#include "formats/convert.h"

namespace mocap::cli {
namespace {

Runner SetupConvert(CLI::App* app) {
  struct Args {
    std::string in, out, order, up, in_up = "Y";
    double fps = 0;
    ConvertOptions opt;
  };
  auto a = std::make_shared<Args>();
  app->add_option("IN", a->in, "input file (.bvh, .amc, .c3d, .trc, .csv)")->required();
  app->add_option("OUT", a->out, "output file (.bvh, .amc, .c3d, .trc, .csv)")->required();
  app->add_option("--skeleton", a->opt.skeleton,
                  "ASF skeleton of an AMC input, or where an AMC output's ASF goes (default OUT.asf)");
  app->add_option("--units", a->opt.units,
                  "output lengths: mm, cm, m, in or file units per metre (BVH default cm; C3D/TRC/CSV mm)");
  app->add_option("--up", a->up, "output up axis: Y (BVH/ASF default, OpenSim) or Z");
  app->add_option("--order", a->order, "re-express every joint's rotations in this order (XYZ ... ZYX)");
  CLI::Option* fps = app->add_option("--fps", a->fps, "resample to this frame rate (motions by quaternion slerp)");
  app->add_option("--in-units", a->opt.in_units, "length unit of a BVH input (default cm)");
  app->add_option("--in-up", a->in_up, "up axis of a BVH or ASF/AMC input (default Y)");
  app->add_option("--amc-fps", a->opt.amc_fps, "frame rate of an AMC input (default 120)");
  app->add_option("--precision", a->opt.precision, "significant digits (BVH/AMC) or decimals (TRC/CSV)");
  return [a, fps] {
    ConvertOptions o = a->opt;
    if (!a->order.empty()) {
      EulerOrder e;
      if (!ParseEulerOrder(a->order, &e)) throw UsageError("--order must be one of XYZ XZY YXZ YZX ZXY ZYX");
      o.order = e;
    }
    auto axis = [](const std::string& s, const char* flag) {
      if (s == "Y" || s == "y") return 'Y';
      if (s == "Z" || s == "z") return 'Z';
      throw UsageError(std::string(flag) + " must be Y or Z");
    };
    if (!a->up.empty()) o.up = axis(a->up, "--up");
    o.in_up = axis(a->in_up, "--in-up");
    if (fps->count() > 0) {
      RequireRate(a->fps, "--fps");
      o.fps = a->fps;
    }
    RequireRate(o.amc_fps, "--amc-fps");
    if (o.precision != 0 && !(o.precision >= 1 && o.precision <= 17))
      throw UsageError("--precision must be 1..17 (significant digits, or decimals for TRC/CSV)");
    std::cout << ConvertFile(a->in, a->out, o) << "\n";
    return 0;
  };
}

const Registrar kConvert("convert", "convert between BVH, ASF+AMC, C3D, TRC and CSV by extension", SetupConvert);

}  // namespace
}  // namespace mocap::cli
