// Built-in skeleton, marker set and body capsules. Dimensions are those of an adult
// of about 1.75 m (CMU subject proportions); marker offsets place each marker on the
// skin over its landmark, outside the segment's capsule.
#include "core/body_model.h"

namespace mocap {

namespace {
using V = Eigen::Vector3d;
using C = Channel;

Joint MakeJoint(const std::string& name, int parent, V offset, std::vector<Channel> ch) {
  Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = offset;
  j.channels = std::move(ch);
  return j;
}
Joint EndSite(const std::string& name, int parent, V offset) {
  Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = offset;
  j.end_site = true;
  return j;
}
}  // namespace

const std::vector<std::string>& CmuMarkerLabels() {
  static const std::vector<std::string> labels = {
      "LFWT", "RFWT", "LBWT", "RBWT", "LTHI", "LKNE", "LSHN", "LANK", "LHEE", "LMT5", "LTOE",
      "RTHI", "RKNE", "RSHN", "RANK", "RHEE", "RMT5", "RTOE", "CLAV", "STRN", "C7",
      "T10",  "RBAC", "LFHD", "RFHD", "LBHD", "RBHD", "LSHO", "LUPA", "LELB", "LFRM",
      "LWRA", "LWRB", "LFIN", "RSHO", "RUPA", "RELB", "RFRM", "RWRA", "RWRB", "RFIN"};
  return labels;
}

double BuiltinStandingRootHeight() { return 0.06 + 0.41 + 0.42 + 0.08; }

Skeleton BuiltinSkeleton() {
  Skeleton s;
  // Legs flex about Y (the lateral axis) first; the middle angle (abduction) stays small.
  const std::vector<C> leg = {C::kYrot, C::kXrot, C::kZrot};
  const std::vector<C> arm = {C::kXrot, C::kZrot, C::kYrot};
  const std::vector<C> elbow = {C::kZrot, C::kXrot, C::kYrot};
  const int hips = s.Add(MakeJoint("Hips", -1, V(0, 0, 0),
                                   {C::kXpos, C::kYpos, C::kZpos, C::kZrot, C::kYrot, C::kXrot}));
  for (int side = 0; side < 2; ++side) {
    const std::string p = side == 0 ? "Left" : "Right";
    const double y = side == 0 ? 1.0 : -1.0;
    const int up = s.Add(MakeJoint(p + "UpLeg", hips, V(0, 0.09 * y, -0.06), leg));
    const int knee = s.Add(MakeJoint(p + "Leg", up, V(0, 0, -0.41), leg));
    const int foot = s.Add(MakeJoint(p + "Foot", knee, V(0, 0, -0.42), leg));
    s.Add(EndSite(p + "Toe", foot, V(0.17, 0, -0.06)));
  }
  const int spine = s.Add(MakeJoint("Spine", hips, V(0, 0, 0.10), leg));
  const int neck = s.Add(MakeJoint("Neck", spine, V(0, 0, 0.42), leg));
  s.Add(EndSite("HeadTop", neck, V(0.02, 0, 0.22)));
  for (int side = 0; side < 2; ++side) {
    const std::string p = side == 0 ? "Left" : "Right";
    const double y = side == 0 ? 1.0 : -1.0;
    const int arm_j = s.Add(MakeJoint(p + "Arm", spine, V(0, 0.18 * y, 0.37), arm));
    const int fore = s.Add(MakeJoint(p + "ForeArm", arm_j, V(0, 0.28 * y, 0), elbow));
    // The hand's twist about its own axis is not seen by a single finger marker.
    const int hand = s.Add(MakeJoint(p + "Hand", fore, V(0, 0.25 * y, 0), {C::kZrot, C::kXrot}));
    s.Add(EndSite(p + "HandEnd", hand, V(0, 0.18 * y, 0)));
  }
  s.Finalize();
  return s;
}

MarkerSet BuiltinMarkerSet() {
  MarkerSet ms;
  ms.name = "cmu-41";
  auto add = [&](const std::string& n, const std::string& seg, V off) {
    ms.markers.push_back({n, seg, off});
  };
  add("LFWT", "Hips", V(0.07, 0.12, 0.03));
  add("RFWT", "Hips", V(0.07, -0.12, 0.03));
  add("LBWT", "Hips", V(-0.09, 0.07, 0.05));
  add("RBWT", "Hips", V(-0.09, -0.07, 0.05));
  for (int side = 0; side < 2; ++side) {
    const std::string L = side == 0 ? "L" : "R";
    const std::string p = side == 0 ? "Left" : "Right";
    const double y = side == 0 ? 1.0 : -1.0;
    add(L + "THI", p + "UpLeg", V(0.02, 0.08 * y, -0.20));
    add(L + "KNE", p + "UpLeg", V(0.0, 0.06 * y, -0.41));
    add(L + "SHN", p + "Leg", V(0.05, 0.035 * y, -0.20));
    add(L + "ANK", p + "Leg", V(0.0, 0.05 * y, -0.42));
    add(L + "HEE", p + "Foot", V(-0.07, 0.0, -0.03));
    add(L + "MT5", p + "Foot", V(0.10, 0.045 * y, -0.06));
    add(L + "TOE", p + "Foot", V(0.13, 0.0, 0.0));
  }
  add("CLAV", "Spine", V(0.10, 0.0, 0.36));
  add("STRN", "Spine", V(0.11, 0.0, 0.22));
  add("C7", "Spine", V(-0.10, 0.0, 0.40));
  add("T10", "Spine", V(-0.11, 0.0, 0.18));
  add("RBAC", "Spine", V(-0.11, -0.08, 0.28));
  add("LFHD", "Neck", V(0.09, 0.06, 0.15));
  add("RFHD", "Neck", V(0.09, -0.06, 0.15));
  add("LBHD", "Neck", V(-0.07, 0.06, 0.15));
  add("RBHD", "Neck", V(-0.07, -0.06, 0.15));
  for (int side = 0; side < 2; ++side) {
    const std::string L = side == 0 ? "L" : "R";
    const std::string p = side == 0 ? "Left" : "Right";
    const double y = side == 0 ? 1.0 : -1.0;
    add(L + "SHO", p + "Arm", V(0.0, 0.02 * y, 0.06));
    add(L + "UPA", p + "Arm", V(-0.03, 0.14 * y, 0.04));
    add(L + "ELB", p + "Arm", V(-0.045, 0.28 * y, 0.0));
    add(L + "FRM", p + "ForeArm", V(-0.03, 0.13 * y, 0.03));
    add(L + "WRA", p + "ForeArm", V(0.035, 0.25 * y, 0.0));
    add(L + "WRB", p + "ForeArm", V(-0.035, 0.25 * y, 0.0));
    add(L + "FIN", p + "Hand", V(0.0, 0.09 * y, 0.03));
  }
  // Keep the customary label order.
  MarkerSet ordered;
  ordered.name = ms.name;
  for (const auto& l : CmuMarkerLabels()) ordered.markers.push_back(ms.markers[ms.Find(l)]);
  return ordered;
}

std::vector<BodyCapsule> BuiltinCapsules() {
  std::vector<BodyCapsule> c;
  c.push_back({"Hips", V(0, 0.09, -0.06), V(0, -0.09, -0.06), 0.08});
  for (int side = 0; side < 2; ++side) {
    const std::string p = side == 0 ? "Left" : "Right";
    const double y = side == 0 ? 1.0 : -1.0;
    c.push_back({p + "UpLeg", V(0, 0, -0.03), V(0, 0, -0.38), 0.05});
    c.push_back({p + "Leg", V(0, 0, -0.03), V(0, 0, -0.39), 0.04});
    c.push_back({p + "Foot", V(-0.02, 0, -0.02), V(0.15, 0, -0.055), 0.025});
    c.push_back({p + "Arm", V(0, 0.03 * y, 0), V(0, 0.26 * y, 0), 0.035});
    c.push_back({p + "ForeArm", V(0, 0.02 * y, 0), V(0, 0.24 * y, 0), 0.025});
    c.push_back({p + "Hand", V(0, 0.01 * y, 0), V(0, 0.12 * y, 0), 0.015});
  }
  c.push_back({"Spine", V(0, 0, 0.02), V(0, 0, 0.30), 0.085});
  c.push_back({"Neck", V(0, 0, 0.12), V(0, 0, 0.14), 0.08});
  return c;
}

}  // namespace mocap
