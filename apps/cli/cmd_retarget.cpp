// `mocap retarget`: a motion onto another skeleton (other proportions, other joint
// names through a map file), root path scaled, foot plants held.
#include <filesystem>
#include <iostream>

#include "apps/cli/command.h"
#include "apps/cli/options.h"
#include "formats/convert.h"
#include "retarget/motion_io.h"
#include "retarget/graph_clips.h"
#include "retarget/retarget.h"

namespace mocap::cli {
namespace {

struct RetargetArgs {
  std::string in, asf, target, map, out, report, units = "cm", order;
  char up = 'Y';
  bool no_lock = false;
  RetargetOptions o;
};

Runner SetupRetarget(CLI::App* app) {
  auto a = std::make_shared<RetargetArgs>();
  app->add_option("motion", a->in, "source motion (.bvh, or .amc with --asf)")->required();
  app->add_option("--asf", a->asf, "the source AMC's skeleton (default: beside it)");
  app->add_option("--skeleton", a->target, "target skeleton (.bvh; its first frame is ignored)")->required();
  app->add_option("--map", a->map, "joint map: 'source target' per line (default: same names)");
  app->add_option("--out", a->out, "retargeted motion (.bvh or .amc)")->required();
  app->add_option("--root-scale", a->o.root_scale, "scale of the root path (0: leg-length ratio)")
      ->capture_default_str();
  app->add_flag("--no-lock-feet", a->no_lock, "do not hold the source's foot plants");
  app->add_option("--floor", a->o.feet.floor_z, "floor height, metres")->capture_default_str();
  app->add_option("--units", a->units, "length unit of the BVH files read and written: mm, cm, m, in or units per metre")
      ->capture_default_str();
  app->add_option("--up", a->up, "up axis of the BVH (and ASF) files read and written: Y or Z")->capture_default_str();
  app->add_option("--order", a->order, "re-express every rotation in this Euler order");
  app->add_option("--report", a->report, "write the figures as JSON");
  return [a] {
    a->o.lock_feet = !a->no_lock;
    Validate(a->o, "retarget");
    RequireFile(a->in, "motion");
    RequireFile(a->target, "target skeleton");
    RequireOutput(a->out);
    {
      const std::string in_asf =
          a->asf.empty() && LowerExtension(a->in) == ".amc" ? std::filesystem::path(a->in).replace_extension(".asf").string() : a->asf;
      const std::vector<std::string> inputs = {a->in, in_asf, a->target, a->map};
      RequireNotAnInput(a->out, inputs);
      RequireNotAnInput(a->report, inputs);
    }
    const MotionWriteOptions wo = ParseMotionWriteOptions(a->units, a->up, a->order);
    Skeleton src, dst;
    Motion m, unused;
    // The BVH files read are in the same units and up axis as the one written (as in
    // `mocap edit`): a Z-up source and target with --up Z.
    const BvhOptions bvh_in{wo.bvh.file_units_per_metre, wo.bvh.up};
    ReadMotion(a->in, &src, &m, a->asf, bvh_in, wo.asf);
    ReadMotion(a->target, &dst, &unused, "", bvh_in, wo.asf);
    JointMap map;
    if (a->map.empty()) {
      map = SameNameJointMap(src, dst);
      if (map.pairs.empty()) throw Error(a->target + ": no joint names in common with the source (give --map)");
    } else {
      RequireFile(a->map, "joint map");
      map = ReadJointMap(a->map);
    }
    // The source first re-rested in the target's rest posture (as graph build does), so
    // that rest poses oriented differently (a T-pose against an A-pose, a skeleton
    // facing another way) keep the pose relative to the body rather than the raw angles.
    Skeleton rested;
    Motion rested_motion;
    graph::RestOnTarget(src, m, dst, map, &rested, &rested_motion);
    RetargetSummary s;
    Motion out;
    NamingFile(a->map.empty() ? a->target : a->map, [&] { out = Retarget(rested, rested_motion, dst, map, a->o, &s); });
    WriteMotion(a->out, dst, out, wo);
    Report rep;
    rep.Add("retarget", "frames", m.num_frames, "count");
    rep.Add("retarget", "joints mapped", s.mapped_joints, "count");
    rep.Add("retarget", "root path scale", s.root_scale, "ratio");
    if (a->o.lock_feet) {
      rep.Add("feet", "plants", s.feet.plants, "count");
      rep.Add("feet", "largest slide in a plant, before locking", 1000 * s.feet.before.max_slide_m, "mm");
      rep.Add("feet", "largest slide in a plant", 1000 * s.feet.after.max_slide_m, "mm");
      rep.Add("feet", "frames below the floor", s.feet.after.frames_below_floor, "count");
    }
    EmitReport(rep, a->report);
    return 0;
  };
}

Registrar retarget("retarget", "a motion onto another skeleton: scaled root path, feet held", SetupRetarget);

}  // namespace
}  // namespace mocap::cli
