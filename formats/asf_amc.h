// Acclaim ASF (skeleton) and AMC (motion) files, and their exact conversion to and
// from the library's BVH-style Skeleton + Motion.
//
// Conventions of the Acclaim format (row vectors, as its specification writes them):
// a bone's local transform is L = C^-1 M C B, with C the bone's `axis` rotation, M the
// motion rotation of its dofs applied in the order listed, B the translation to the
// bone's start (its parent's tip). In column form the bone's world rotation is
// W = W_parent * C * M * C^-1 and its tip is start + W * (length * direction).
// "axis 10 20 30 XYZ" gives angles about x, y and z and applies X first, so the column
// matrix is Rz(30) * Ry(20) * Rx(10).
//
// AsfSkeleton and AmcMotion keep the file's numbers: lengths in the file's units
// (the ones the `:units length` multiplier speaks of), angles in radians. The file's
// base length unit is taken as the inch (what the CMU database, the main source of
// ASF/AMC, documents): metres = value * 0.0254 / length_multiplier, unless
// AsfConvertOptions::metres_per_unit says otherwise.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/skeleton.h"

namespace mocap {

struct AsfBone {
  std::string name;
  int id = 0;
  int parent = -1;                                   // index in bones; -1: the root
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // unit vector, file axes
  double length = 0.0;                               // file length units
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();    // radians about x, y, z
  std::array<int, 3> axis_order = {0, 1, 2};         // applied first .. last ("XYZ")
  std::vector<Channel> dofs;                         // rx -> kXrot, tx -> kXpos, as listed
  std::vector<std::pair<double, double>> limits;     // one per dof or empty (may be +-inf)
};

struct AsfSkeleton {
  std::string version = "1.10";
  std::string name = "mocap";
  double mass = 1.0;
  double length_unit = 1.0;  // the `:units length` multiplier
  bool degrees = true;       // `:units angle deg|rad`
  std::string documentation;
  std::vector<Channel> root_order;  // the AMC root columns, e.g. TX TY TZ RX RY RZ
  std::array<int, 3> root_axis = {0, 1, 2};
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d orientation = Eigen::Vector3d::Zero();  // radians
  std::vector<AsfBone> bones;  // parents before children

  int Find(const std::string& bone) const;  // -1 if absent
  // Values per AMC frame: the root's columns, then each bone's dofs in bone order.
  int num_values() const;
  std::vector<int> FirstValue() const;  // index of each bone's first value
};

struct AmcMotion {
  double frame_time = 1.0 / 120.0;  // AMC files carry no rate; CMU's is 120 Hz
  int first_frame = 1;
  int num_frames = 0;
  int num_values = 0;
  std::vector<double> values;  // num_frames x num_values; radians and file length units
  const double* frame(int f) const { return values.data() + size_t(f) * num_values; }
  double* frame(int f) { return values.data() + size_t(f) * num_values; }
};

AsfSkeleton ParseAsf(std::string_view text, const std::string& path_for_errors);
AsfSkeleton ReadAsf(const std::string& path);
AmcMotion ParseAmc(std::string_view text, const std::string& path_for_errors,
                   const AsfSkeleton& asf);
AmcMotion ReadAmc(const std::string& path, const AsfSkeleton& asf);

std::string AsfToString(const AsfSkeleton& asf);
std::string AmcToString(const AsfSkeleton& asf, const AmcMotion& amc, int precision = 8);
void WriteAsf(const std::string& path, const AsfSkeleton& asf);
void WriteAmc(const std::string& path, const AsfSkeleton& asf, const AmcMotion& amc,
              int precision = 8);

// Acclaim forward kinematics in file axes and units for one frame of AMC values.
// Index 0 is the root (its rotation and position); index i + 1 is bone i: its world
// rotation and the world position of its tip.
void AsfForwardKinematics(const AsfSkeleton& asf, const double* values,
                          std::vector<Eigen::Matrix3d>* rotation,
                          std::vector<Eigen::Vector3d>* tip);

struct AsfConvertOptions {
  char up = 'Y';                    // the ASF's up axis ('Y' for CMU, or 'Z')
  double metres_per_unit = 0.0;     // 0: 0.0254 / length multiplier (inches)
  // Rotation order for joints whose bone axis is not the identity (their rotation is
  // re-expressed, exactly); other joints keep their dofs as channels unchanged.
  std::optional<EulerOrder> order;  // default ZYX
  double length_unit = 1.0;         // the `:units length` multiplier when writing
};

// ASF + AMC -> Skeleton + Motion (metres, radians, Z up). One joint per bone at the
// bone's start, the root joint named "root", an End Site at every leaf bone's tip.
void AsfAmcToMotion(const AsfSkeleton& asf, const AmcMotion& amc, const AsfConvertOptions& opt,
                    Skeleton* skel, Motion* motion);
// The ASF an AMC is read with when none is given: FILE.asf beside it, else the only .asf
// in its folder; "" when there is none or several (the caller asks for --skeleton).
std::string AsfBesideAmc(const std::string& amc_path);

// AMC files carry no frame rate and are read as 120 Hz (CMU's): a warning naming the
// rate to read PATH back with when `frame_time` is another rate's.
void WarnOfAmcRate(const std::string& path, double frame_time);

// The inverse of AsfAmcToMotion for the same ASF and options: the motion (of the
// skeleton AsfAmcToMotion made from `asf`, perhaps edited or resampled) as AMC values of
// the ASF's own bones, dofs and axes, so that the ASF is kept as it is. A rotation
// outside a bone's dofs (an edit that moved a hinge off its axis) is projected onto
// them. Returns false, and says why in `why`, when the skeleton is not that ASF's or a
// bone's dofs cannot be solved for (an axis given twice).
bool MotionToAmcOfAsf(const AsfSkeleton& asf, const Skeleton& skel, const Motion& motion,
                      const AsfConvertOptions& opt, AmcMotion* amc, std::string* why = nullptr);
// Skeleton + Motion -> ASF + AMC with the same world joint positions. A joint becomes
// the bone from it to its children; children at other offsets get extra bones named
// "<joint>_<child>". Needs exactly one root.
void MotionToAsfAmc(const Skeleton& skel, const Motion& motion, const AsfConvertOptions& opt,
                    AsfSkeleton* asf, AmcMotion* amc);

}  // namespace mocap
