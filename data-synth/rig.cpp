// Synthetic rig generation.
#include "data-synth/rig.h"

#include <cmath>
#include <random>

#include "core/error.h"
#include "core/rotation.h"

namespace mocap::synth {

bool StudioOptions::IsValid(std::string* e) const {
  if (cameras < 1 || cameras > 256) return *e = "cameras must be 1..256", false;
  if (width < 16 || height < 16 || width > 16384 || height > 16384)
    return *e = "resolution must be 16..16384 pixels", false;
  if (!(radius > 0.5 && radius < 100)) return *e = "radius must be 0.5..100 m", false;
  if (!(fx > 10 && fx < 1e5)) return *e = "fx must be 10..1e5 px", false;
  return true;
}

CameraPose LookAt(const Eigen::Vector3d& c, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - c).normalized();
  Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ());
  if (x.norm() < 1e-9) x = Eigen::Vector3d::UnitX();  // looking straight down or up
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.row(0) = x;
  R.row(1) = y;
  R.row(2) = z;
  return CameraPose::FromRt(R, -R * c);
}

Rig MakeStudioRig(const StudioOptions& o) {
  std::string err;
  if (!o.IsValid(&err)) throw UsageError("rig: " + err);
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Rig rig;
  for (int i = 0; i < o.cameras; ++i) {
    const double az = 2 * kPi * i / o.cameras + Deg2Rad(o.azimuth_jitter_deg) * u(rng);
    const double h = o.mount_height + (i % 2 == 0 ? 1 : -1) * o.height_jitter;
    const Eigen::Vector3d c(o.radius * std::cos(az), o.radius * std::sin(az), h);
    Camera cam;
    cam.name = "cam" + std::to_string(i);
    char serial[32];
    std::snprintf(serial, sizeof(serial), "SYN-%04d", i);
    cam.serial = serial;
    Intrinsics& K = cam.intrinsics;
    K.width = o.width;
    K.height = o.height;
    K.model = o.model;
    K.fx = o.fx;
    K.fy = o.fx;
    K.cx = (o.width - 1) / 2.0 + 3.0 * u(rng);
    K.cy = (o.height - 1) / 2.0 + 3.0 * u(rng);
    K.dist = {o.k1, o.k2, 0, 0, 0};
    cam.pose = LookAt(c, Eigen::Vector3d(0, 0, o.aim_height));
    rig.cameras.push_back(cam);
  }
  return rig;
}

StudioOptions ParseRigSpec(const std::string& spec) {
  StudioOptions o;
  if (spec == "studio-8") return o;
  if (spec.rfind("studio-", 0) == 0 || spec.rfind("ring:", 0) == 0) {
    std::string rest = spec.substr(spec[0] == 's' ? 7 : 5);
    size_t pos = 0;
    try {
      o.cameras = std::stoi(rest, &pos);
    } catch (...) {
      throw UsageError("rig spec '" + spec + "': expected a camera count");
    }
    rest = rest.substr(pos);
    while (!rest.empty()) {
      if (rest[0] != ':') throw UsageError("rig spec '" + spec + "': expected ':'");
      rest = rest.substr(1);
      const size_t n = rest.find(':');
      const std::string part = rest.substr(0, n);
      rest = n == std::string::npos ? "" : rest.substr(n);
      if (part == "fisheye") {
        o.model = LensModel::kFisheyeKB;
        o.k1 = 0.02;
        o.k2 = -0.005;
        o.fx = 600;
      } else if (part.find('x') != std::string::npos) {
        if (std::sscanf(part.c_str(), "%dx%d", &o.width, &o.height) != 2)
          throw UsageError("rig spec '" + spec + "': bad resolution '" + part + "'");
        o.fx = 1000.0 * o.width / 1280.0;
      } else {
        throw UsageError("rig spec '" + spec + "': unknown part '" + part + "'");
      }
    }
    std::string err;
    if (!o.IsValid(&err)) throw UsageError("rig spec '" + spec + "': " + err);
    return o;
  }
  throw UsageError("unknown rig '" + spec + "' (studio-8, studio-N or ring:N[:WxH][:fisheye])");
}

}  // namespace mocap::synth
