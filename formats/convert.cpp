// Conversion and description of files by extension.
#include "formats/convert.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "core/error.h"
#include "core/fileio.h"
#include "core/warn.h"
#include "formats/asf_amc.h"
#include "formats/bvh.h"
#include "formats/c3d.h"
#include "formats/markers_csv.h"
#include "formats/resample.h"
#include "formats/text.h"
#include "formats/trc.h"

namespace mocap {

std::string LowerExtension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

FileKind KindOfPath(const std::string& path) {
  const std::string e = LowerExtension(path);
  if (e == ".bvh") return FileKind::kBvh;
  if (e == ".asf") return FileKind::kAsf;
  if (e == ".amc") return FileKind::kAmc;
  if (e == ".c3d") return FileKind::kC3d;
  if (e == ".trc") return FileKind::kTrc;
  if (e == ".csv") return FileKind::kCsv;
  return FileKind::kUnknown;
}
bool IsMotionKind(FileKind k) { return k == FileKind::kBvh || k == FileKind::kAmc || k == FileKind::kAsf; }
bool IsMarkerKind(FileKind k) { return k == FileKind::kC3d || k == FileKind::kTrc || k == FileKind::kCsv; }

double ParseUnitsPerMetre(const std::string& s) {
  if (s == "mm") return 1000.0;
  if (s == "cm") return 100.0;
  if (s == "m") return 1.0;
  if (s == "in" || s == "inch") return 1.0 / 0.0254;
  double v;
  if (ParseDouble(s, &v) && v > 0) return v;
  throw UsageError("units must be mm, cm, m, in or a number of file units per metre, not '" + s + "'");
}

namespace {

std::string Fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof(b), f, v);
  return b;
}

std::string AsfFor(const std::string& amc, const ConvertOptions& opt) {
  if (!opt.skeleton.empty()) return opt.skeleton;
  const std::string beside = AsfBesideAmc(amc);
  if (!beside.empty()) return beside;
  throw UsageError(amc + ": an AMC file needs its skeleton: --skeleton FILE.asf (none, or several, beside it)");
}

struct LoadedMotion {
  Skeleton skel;
  Motion motion;
  double length_unit = 0;  // the ASF's multiplier when read from ASF/AMC
  std::optional<AsfSkeleton> asf;  // read from ASF/AMC: the skeleton and the values as read
  AmcMotion amc;
  AsfConvertOptions read_with;     // how they became skel and motion
};

LoadedMotion LoadMotion(const std::string& in, const ConvertOptions& opt) {
  LoadedMotion L;
  const FileKind k = KindOfPath(in);
  if (k == FileKind::kBvh) {
    BvhOptions bo;
    bo.file_units_per_metre = ParseUnitsPerMetre(opt.in_units);
    bo.up = opt.in_up;
    BvhFile f = ReadBvh(in, bo);
    L.skel = std::move(f.skeleton);
    L.motion = std::move(f.motion);
  } else if (k == FileKind::kAmc) {
    const AsfSkeleton asf = ReadAsf(AsfFor(in, opt));
    AmcMotion amc = ReadAmc(in, asf);
    amc.frame_time = 1.0 / opt.amc_fps;
    AsfConvertOptions ao;
    ao.up = opt.in_up;
    ao.order = opt.order;
    AsfAmcToMotion(asf, amc, ao, &L.skel, &L.motion);
    L.length_unit = asf.length_unit;
    L.asf = asf;
    L.amc = std::move(amc);
    L.read_with = ao;
  } else {
    throw UsageError(in + ": an ASF holds no motion; convert the AMC with --skeleton FILE.asf");
  }
  return L;
}

MarkerTrajectories YUp(MarkerTrajectories m) {
  for (Eigen::Vector3d& p : m.points) p = Eigen::Vector3d(p.x(), p.z(), -p.y());
  return m;
}

}  // namespace

namespace {
// Leaves out the carried C3D parameters that hold positions (FORCE_PLATFORM: corners and
// origins) and, with `axes`, POINT:X_SCREEN/Y_SCREEN, when the points change units or
// axes: carried, they would no longer match the points. Says so when something goes.
void DropGeometry(std::vector<C3dGroup>* groups, const std::string& out, const std::string& why, bool axes) {
  bool plates = false;
  std::erase_if(*groups, [&](const C3dGroup& g) { return g.name == "FORCE_PLATFORM" && (plates = true); });
  if (axes)
    for (C3dGroup& g : *groups)
      if (g.name == "POINT")
        std::erase_if(g.parameters, [](const C3dParameter& p) { return p.name == "X_SCREEN" || p.name == "Y_SCREEN"; });
  if (plates) Warn(out + ": the FORCE_PLATFORM parameters are left out: " + why);
}
}  // namespace

C3dFile ReadMarkerFile(const std::string& in) {
  C3dFile c3d;
  const FileKind ki = KindOfPath(in);
  if (ki == FileKind::kC3d) {
    c3d = ReadC3dFile(in);
  } else if (ki == FileKind::kTrc) {
    TrcReadInfo info;
    c3d.markers = ParseTrc(ReadFile(in), in, &info);
    for (const std::string& w : info.warnings) Warn(in + ": " + w);
    c3d.first_frame = info.first_frame;
    c3d.first_time = info.first_time;
  } else if (ki == FileKind::kCsv) {
    c3d.markers = ReadMarkersCsv(in);
  } else {
    throw UsageError(in + ": not a marker file (.c3d, .trc or .csv)");
  }
  if (ki != FileKind::kC3d) c3d.point_scale = 0;  // no residual scale to keep
  return c3d;
}

bool ResampleMarkerFile(C3dFile* f, double fps) {
  // The first frame keeps its time: frame n at (n - 1) / rate.
  f->first_frame = 1 + int(std::lround((f->first_frame - 1) * fps / f->markers.fps));
  f->markers = ResampleMarkers(f->markers, fps);
  const bool dropped = f->analog.num_channels() > 0;
  f->analog = C3dAnalog();
  // Force plates name analog channels, which are gone.
  std::erase_if(f->other_parameters, [](const C3dGroup& g) { return g.name == "FORCE_PLATFORM"; });
  return dropped;
}

void WriteMarkerFile(const std::string& out, const C3dFile& c3d, std::string units, int precision) {
  const FileKind ko = KindOfPath(out);
  const MarkerTrajectories& m = c3d.markers;
  // Millimetres by default; a C3D in metres stays in metres as C3D (its float data).
  if (units.empty()) units = (c3d.point_units == "m" && ko == FileKind::kC3d) ? "m" : "mm";
  if (ko == FileKind::kC3d) {
    if (units != "mm" && units != "m") throw UsageError("C3D units are mm or m");
    C3dWriteOptions wo;
    wo.units = units;
    // The other parameter groups (force plates, events, subjects) go along, unless the
    // lengths some of them hold (force plate corners) would now be in other units.
    std::string file_units = c3d.point_units;
    for (char& ch : file_units) ch = char(std::tolower(static_cast<unsigned char>(ch)));
    std::vector<C3dGroup> others = c3d.other_parameters;
    if (units != file_units)
      DropGeometry(&others, out, "they hold lengths in " + c3d.point_units + ", the file is written in " + units, false);
    wo.other_parameters = &others;
    wo.descriptions = c3d.descriptions;
    wo.analog = c3d.analog.num_channels() > 0 ? &c3d.analog : nullptr;
    wo.residual_scale = std::abs(c3d.point_scale);  // 0 (not from a C3D): one that fits
    wo.first_frame = std::max(1, c3d.first_frame);
    if (c3d.first_frame < 1)
      Warn(out + ": C3D numbers frames from 1, so the first frame " + std::to_string(c3d.first_frame) + " is written as 1");
    WriteC3d(out, m, wo);
  } else if (ko == FileKind::kTrc) {
    if (units != "mm" && units != "m" && units != "cm" && units != "in")
      throw UsageError("TRC units are mm, cm, m or in");
    TrcWriteOptions wo;
    wo.units = units;
    if (precision > 0) wo.precision = precision;
    wo.first_frame = c3d.first_frame;
    wo.first_time = c3d.first_time;
    WriteTrc(out, m, wo);
  } else if (ko == FileKind::kCsv) {
    if (units != "mm" && units != "m") throw UsageError("CSV units are mm or m");
    MarkersCsvWriteOptions wo;
    wo.units = units;
    if (precision > 0) wo.precision = precision;
    WriteMarkersCsv(out, m, wo);
  } else {
    throw UsageError(out + ": marker output must be .c3d, .trc or .csv");
  }
}

std::string ConvertFile(const std::string& in, const std::string& out, const ConvertOptions& opt) {
  const FileKind ki = KindOfPath(in), ko = KindOfPath(out);
  if (ki == FileKind::kUnknown) throw UsageError(in + ": unknown extension (bvh, amc, c3d, trc, csv)");
  if (ko == FileKind::kUnknown) throw UsageError(out + ": unknown extension (bvh, amc, c3d, trc, csv)");
  if (opt.up && *opt.up != 'Y' && *opt.up != 'Z') throw UsageError("--up must be Y or Z");
  std::ostringstream sum;
  if (IsMotionKind(ki)) {
    if (!IsMotionKind(ko) || ko == FileKind::kAsf)
      throw UsageError("a motion converts to .bvh or .amc (with its .asf), not " + out);
    // An AMC output's ASF: OUT.asf, or --skeleton when that does not name the input's ASF.
    std::string asf_path;
    if (ko == FileKind::kAmc) {
      const std::string in_asf = ki == FileKind::kAmc ? AsfFor(in, opt) : std::string();
      asf_path = opt.skeleton;
      if (asf_path.empty() || ki == FileKind::kAmc) asf_path = std::filesystem::path(out).replace_extension(".asf").string();
      for (const std::string& i : {in, in_asf})
        if (!i.empty() && SamePath(asf_path, i))
          throw UsageError(out + ": its skeleton " + asf_path + " would replace the input " + i +
                           "; write the AMC under another name");
    }
    LoadedMotion L = LoadMotion(in, opt);
    // A BVH output takes the order in its own axes (BvhWriteOptions::order); an AMC's
    // rotations are re-expressed in the Z-up world's.
    if (opt.order && ko == FileKind::kAmc) ReorderRotations(*opt.order, &L.skel, &L.motion);
    if (opt.fps) L.motion = ResampleMotion(L.skel, L.motion, *opt.fps);
    if (ko == FileKind::kBvh) {
      BvhWriteOptions wo;
      if (!opt.units.empty()) wo.file_units_per_metre = ParseUnitsPerMetre(opt.units);
      if (opt.up) wo.up = *opt.up;
      if (opt.precision > 0) wo.precision = opt.precision;
      wo.order = opt.order;
      WriteBvh(out, L.skel, L.motion, wo);
    } else {
      AsfConvertOptions ao;
      if (opt.up) ao.up = *opt.up;
      if (L.length_unit > 0) ao.length_unit = L.length_unit;
      if (!opt.units.empty()) {
        // Output lengths: `units` file units per metre, with a multiplier of 1.
        ao.length_unit = 1.0;
        ao.metres_per_unit = 1.0 / ParseUnitsPerMetre(opt.units);
      }
      AsfSkeleton asf;
      AmcMotion amc;
      // AMC to AMC in the same axes and units keeps the input's ASF (bones, dofs, axes,
      // limits): the values as read, or the resampled motion solved for its dofs.
      const bool same_frame = L.asf && !opt.order && opt.units.empty() && ao.up == opt.in_up;
      if (same_frame && !opt.fps) {
        asf = *L.asf;
        amc = L.amc;
      } else if (same_frame && MotionToAmcOfAsf(*L.asf, L.skel, L.motion, L.read_with, &amc)) {
        asf = *L.asf;
        amc.first_frame = L.amc.first_frame;
      } else {
        MotionToAsfAmc(L.skel, L.motion, ao, &asf, &amc);
      }
      WarnOfAmcRate(out, L.motion.frame_time);
      WriteAsf(asf_path, asf);
      WriteAmc(out, asf, amc, opt.precision > 0 ? opt.precision : 8);
      sum << "skeleton " << asf_path << ", ";
    }
    sum << L.skel.num_joints() << " joints, " << L.motion.num_frames << " frames at "
        << Fmt("%.6g", 1.0 / L.motion.frame_time) << " Hz -> " << out;
    return sum.str();
  }
  if (!IsMarkerKind(ko)) throw UsageError("marker trajectories convert to .c3d, .trc or .csv, not " + out);
  if (opt.order) throw UsageError("--order applies to motions, not marker files");
  C3dFile c3d = ReadMarkerFile(in);
  MarkerTrajectories& m = c3d.markers;
  bool analog_dropped = false;
  if (opt.fps) analog_dropped = ResampleMarkerFile(&c3d, *opt.fps);
  if (opt.up && *opt.up == 'Y') {
    m = YUp(m);
    if (ko == FileKind::kC3d) DropGeometry(&c3d.other_parameters, out, "they hold positions in the Z-up axes", true);
  }
  WriteMarkerFile(out, c3d, opt.units, opt.precision);
  sum << m.num_markers() << " markers, " << m.num_frames << " frames at " << Fmt("%.6g", m.fps) << " Hz -> "
      << out;
  if (analog_dropped) sum << " (analog channels dropped by resampling)";
  return sum.str();
}

namespace {

void DescribeGaps(const MarkerTrajectories& m, std::ostringstream& o) {
  long missing = 0, gaps = 0, longest = 0;
  std::ostringstream per;
  for (int k = 0; k < m.num_markers(); ++k) {
    long mk = 0, gk = 0, lk = 0, run = 0;
    for (int f = 0; f < m.num_frames; ++f) {
      if (!m.valid(f, k)) {
        ++mk;
        if (run++ == 0) ++gk;
        lk = std::max(lk, run);
      } else {
        run = 0;
      }
    }
    missing += mk;
    gaps += gk;
    longest = std::max(longest, lk);
    per << "  " << m.labels[k];
    if (mk == m.num_frames && mk > 0) per << ": never seen\n";
    else if (gk) per << ": " << gk << " gaps, " << mk << " missing frames, longest " << lk << "\n";
    else per << ": complete\n";
  }
  o << "gaps:     " << gaps << " in " << missing << " missing samples of "
    << long(m.num_frames) * m.num_markers() << ", longest " << longest << " frames\n";
  o << "markers:\n" << per.str();
}

void DescribeMarkers(const MarkerTrajectories& m, std::ostringstream& o) {
  o << "markers:  " << m.num_markers() << "\nframes:   " << m.num_frames << "\nrate:     " << Fmt("%.6g", m.fps)
    << " Hz (" << Fmt("%.6g", m.num_frames / m.fps) << " s)\n";
  DescribeGaps(m, o);
}

void DescribeSkeleton(const Skeleton& s, const Motion& mo, std::ostringstream& o) {
  int ends = 0;
  for (const Joint& j : s.joints) ends += j.end_site;
  o << "joints:   " << s.num_joints() - ends << " (+" << ends << " end sites)\nchannels: " << s.num_channels()
    << "\nframes:   " << mo.num_frames << "\nrate:     " << Fmt("%.6g", 1.0 / mo.frame_time) << " Hz (frame time "
    << Fmt("%.9g", mo.frame_time) << " s, " << Fmt("%.6g", mo.num_frames * mo.frame_time) << " s)\n";
  o << "hierarchy (file axes and units):\n";
  std::vector<int> depth(s.joints.size(), 0);
  for (size_t i = 0; i < s.joints.size(); ++i) {
    const Joint& j = s.joints[i];
    if (j.parent >= 0) depth[i] = depth[j.parent] + 1;
    o << "  " << std::string(size_t(depth[i]) * 2, ' ') << (j.end_site ? "End Site" : j.name) << "  offset ("
      << Fmt("%g", j.offset.x()) << ", " << Fmt("%g", j.offset.y()) << ", " << Fmt("%g", j.offset.z()) << ")";
    if (!j.channels.empty()) {
      o << "  ";
      for (Channel c : j.channels) o << ' ' << ChannelName(c);
    }
    o << "\n";
  }
}

}  // namespace

std::string DescribeFile(const std::string& path, const std::string& skeleton) {
  std::ostringstream o;
  o << path << "\n";
  switch (KindOfPath(path)) {
    case FileKind::kBvh: {
      BvhOptions raw;  // file axes and units: channels as the file names them
      raw.up = 'Z';
      raw.file_units_per_metre = 1.0;
      const BvhFile f = ReadBvh(path, raw);
      o << "format:   BVH\n";
      DescribeSkeleton(f.skeleton, f.motion, o);
      break;
    }
    case FileKind::kAsf:
    case FileKind::kAmc: {
      const bool amc = KindOfPath(path) == FileKind::kAmc;
      ConvertOptions co;
      co.skeleton = skeleton;
      const std::string asf_path = amc ? AsfFor(path, co) : path;
      const AsfSkeleton a = ReadAsf(asf_path);
      o << "format:   Acclaim " << (amc ? "AMC (skeleton " + asf_path + ")" : "ASF") << "\nunits:    length x"
        << Fmt("%g", a.length_unit) << ", angles in " << (a.degrees ? "degrees" : "radians") << "\nbones:    "
        << a.bones.size() << "\nvalues:   " << a.num_values() << " per frame\n";
      if (amc) {
        const AmcMotion m = ReadAmc(path, a);
        o << "frames:   " << m.num_frames << " (numbered from " << m.first_frame << "; AMC carries no rate)\n";
      }
      o << "root:     order";
      for (Channel c : a.root_order) o << ' ' << ChannelName(c);
      o << "\nbones:\n";
      for (const AsfBone& b : a.bones) {
        o << "  " << b.name << " (parent " << (b.parent < 0 ? std::string("root") : a.bones[b.parent].name)
          << ") length " << Fmt("%g", b.length) << " dof";
        if (b.dofs.empty()) o << " none";
        for (Channel c : b.dofs) o << ' ' << (IsRotation(c) ? 'r' : 't') << char('x' + ChannelAxis(c));
        o << "\n";
      }
      break;
    }
    case FileKind::kC3d: {
      const C3dFile f = ParseC3d(ReadFile(path), path);  // its warnings are listed below
      o << "format:   C3D, " << f.processor << ", " << (f.float_data ? "float" : "integer") << " data, POINT:SCALE "
        << Fmt("%g", f.point_scale) << ", POINT:UNITS " << f.point_units << "\nfirst frame: " << f.first_frame
        << "\n";
      if (f.header_frames != f.markers.num_frames) o << "claimed frames: " << f.header_frames << "\n";
      for (const std::string& w : f.warnings) o << "note:     " << w << "\n";
      o << "analog:   " << f.analog.num_channels() << " channels";
      if (f.analog.num_channels())
        o << " at " << Fmt("%.6g", f.analog.rate) << " Hz (" << f.analog.samples_per_frame << " per frame)";
      o << "\n";
      for (int c = 0; c < f.analog.num_channels(); ++c)
        o << "  " << f.analog.labels[c] << (f.analog.units[c].empty() ? "" : " [" + f.analog.units[c] + "]")
          << (f.analog.descriptions[c].empty() ? "" : "  " + f.analog.descriptions[c]) << "\n";
      DescribeMarkers(f.markers, o);
      break;
    }
    case FileKind::kTrc: {
      TrcReadInfo info;
      const MarkerTrajectories m = ParseTrc(ReadFile(path), path, &info);
      o << "format:   TRC, units " << info.units << "\n";
      for (const std::string& w : info.warnings) o << "note:     " << w << "\n";
      DescribeMarkers(m, o);
      break;
    }
    case FileKind::kCsv: {
      o << "format:   marker CSV\n";
      DescribeMarkers(ReadMarkersCsv(path), o);
      break;
    }
    default:
      throw UsageError(path + ": unknown extension (bvh, asf, amc, c3d, trc, csv)");
  }
  return o.str();
}

}  // namespace mocap
