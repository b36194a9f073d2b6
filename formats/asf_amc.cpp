// ASF/AMC parsing, writing, Acclaim forward kinematics and the conversions to and
// from Skeleton + Motion. Parse errors name the file and line.
#include "formats/asf_amc.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <unordered_map>

#include "core/error.h"
#include "core/warn.h"
#include "core/fileio.h"
#include "formats/text.h"

namespace mocap {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string Lower(std::string_view s) {
  std::string o(s);
  for (char& c : o) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return o;
}

bool ParseDof(std::string_view w, Channel* c) {
  const std::string s = Lower(w);
  if (s.size() != 2 || (s[0] != 'r' && s[0] != 't') || s[1] < 'x' || s[1] > 'z') return false;
  *c = static_cast<Channel>((s[0] == 'r' ? 3 : 0) + (s[1] - 'x'));
  return true;
}
std::string DofName(Channel c, bool upper) {
  std::string s;
  s += IsRotation(c) ? 'r' : 't';
  s += char('x' + ChannelAxis(c));
  if (upper)
    for (char& ch : s) ch = static_cast<char>(std::toupper(ch));
  return s;
}
bool ParseAxisOrder(std::string_view w, std::array<int, 3>* o) {
  if (w.size() != 3) return false;
  for (int i = 0; i < 3; ++i) {
    const char c = static_cast<char>(std::toupper(static_cast<unsigned char>(w[i])));
    if (c < 'X' || c > 'Z') return false;
    (*o)[i] = c - 'X';
  }
  return (*o)[0] != (*o)[1] && (*o)[1] != (*o)[2] && (*o)[0] != (*o)[2];
}
std::string AxisOrderName(const std::array<int, 3>& o) {
  return {char('X' + o[0]), char('X' + o[1]), char('X' + o[2])};
}
// Column matrix of angles about x, y, z applied in `order` (first listed first).
Eigen::Matrix3d AxisMatrix(const Eigen::Vector3d& a, const std::array<int, 3>& order) {
  return AxisRotation(order[2], a[order[2]]) * AxisRotation(order[1], a[order[1]]) *
         AxisRotation(order[0], a[order[0]]);
}
bool NearIdentity(const Eigen::Matrix3d& R) { return (R - Eigen::Matrix3d::Identity()).norm() < 1e-12; }

// A limit value: a finite number or +-inf.
bool ParseLimit(std::string_view s, double* v) {
  const std::string l = Lower(Trim(s));
  if (l == "inf" || l == "+inf") return *v = kInf, true;
  if (l == "-inf") return *v = -kInf, true;
  return ParseDouble(s, v);
}

class AsfParser {
 public:
  AsfParser(std::string_view text, const std::string& path) : lr_(text), path_(path) {}
  [[noreturn]] void Fail(const std::string& m) const { throw Error(AtLine(path_, ln_) + m); }
  // Next non-empty, non-comment line split into words; false at the end.
  bool Next() {
    std::string_view l;
    while (lr_.Next(&l, &ln_)) {
      const size_t hash = l.find('#');
      if (hash != std::string_view::npos) l = l.substr(0, hash);
      line_ = Trim(l);
      if (line_.empty()) continue;
      SplitWhitespace(line_, &w_);
      return true;
    }
    return false;
  }
  double Num(size_t i, const char* what) const {
    double v;
    if (i >= w_.size() || !ParseDouble(w_[i], &v)) Fail(std::string("expected a number for ") + what);
    return v;
  }
  Eigen::Vector3d Vec(size_t i, const char* what) const { return {Num(i, what), Num(i + 1, what), Num(i + 2, what)}; }

  LineReader lr_;
  const std::string& path_;
  long ln_ = 0;
  std::string_view line_;
  std::vector<std::string_view> w_;
};

}  // namespace

int AsfSkeleton::Find(const std::string& bone) const {
  for (size_t i = 0; i < bones.size(); ++i)
    if (bones[i].name == bone) return static_cast<int>(i);
  return -1;
}
int AsfSkeleton::num_values() const {
  int n = static_cast<int>(root_order.size());
  for (const AsfBone& b : bones) n += static_cast<int>(b.dofs.size());
  return n;
}
std::vector<int> AsfSkeleton::FirstValue() const {
  std::vector<int> f;
  int n = static_cast<int>(root_order.size());
  for (const AsfBone& b : bones) {
    f.push_back(n);
    n += static_cast<int>(b.dofs.size());
  }
  return f;
}

AsfSkeleton ParseAsf(std::string_view text, const std::string& path) {
  AsfParser p(text, path);
  AsfSkeleton a;
  a.name.clear();
  std::vector<AsfBone> bones;
  std::vector<Eigen::Vector3d> raw_axis;  // degrees or radians as written, fixed at the end
  std::vector<std::vector<std::pair<double, double>>> raw_limits;
  bool have_root = false, have_hierarchy = false, have_order = false;
  std::vector<std::pair<std::string, std::vector<std::string>>> links;
  std::vector<long> link_lines;
  Eigen::Vector3d raw_orientation = Eigen::Vector3d::Zero();
  std::string section;
  bool more = p.Next();
  while (more) {
    if (p.w_[0][0] == ':') {
      section = Lower(p.w_[0]);
      if (section == ":version" && p.w_.size() > 1) a.version = std::string(p.w_[1]);
      if (section == ":name" && p.w_.size() > 1) a.name = std::string(Trim(p.line_.substr(5)));
      if (section == ":root") have_root = true;
      if (section == ":hierarchy") have_hierarchy = true;
      more = p.Next();
      continue;
    }
    const std::string key = Lower(p.w_[0]);
    if (section == ":units") {
      if (key == "mass") a.mass = p.Num(1, "mass");
      else if (key == "length") {
        a.length_unit = p.Num(1, "length");
        if (!(a.length_unit > 0)) p.Fail("length multiplier must be positive");
      } else if (key == "angle") {
        const std::string u = p.w_.size() > 1 ? Lower(p.w_[1]) : "";
        if (u == "deg" || u == "degree" || u == "degrees") a.degrees = true;
        else if (u == "rad" || u == "radian" || u == "radians") a.degrees = false;
        else p.Fail("angle must be deg or rad");
      }
      more = p.Next();
    } else if (section == ":documentation") {
      a.documentation += std::string(p.line_) + "\n";
      more = p.Next();
    } else if (section == ":root") {
      if (key == "order") {
        for (size_t i = 1; i < p.w_.size(); ++i) {
          Channel c;
          if (!ParseDof(p.w_[i], &c)) p.Fail("unknown root channel '" + std::string(p.w_[i]) + "'");
          a.root_order.push_back(c);
        }
        if (a.root_order.size() > 6) p.Fail("root order lists more than 6 channels");
        have_order = true;
      } else if (key == "axis") {
        if (p.w_.size() != 2 || !ParseAxisOrder(p.w_[1], &a.root_axis)) p.Fail("root axis must be like XYZ");
      } else if (key == "position") {
        a.position = p.Vec(1, "root position");
      } else if (key == "orientation") {
        raw_orientation = p.Vec(1, "root orientation");
      } else {
        p.Fail("unknown root field '" + std::string(p.w_[0]) + "'");
      }
      more = p.Next();
    } else if (section == ":bonedata") {
      if (key != "begin") p.Fail("expected begin");
      AsfBone b;
      Eigen::Vector3d ax = Eigen::Vector3d::Zero();
      std::vector<std::pair<double, double>> lim;
      bool in_limits = false, have_dir = false;
      while (true) {
        if (!p.Next()) p.Fail("file ends inside a bone");
        const std::string k = Lower(p.w_[0]);
        if (k == "end") break;
        size_t first = 1;
        if (k[0] == '(' && in_limits) {
          first = 0;
        } else {
          in_limits = false;
          if (k == "id") {
            long id;
            if (p.w_.size() < 2 || !ParseInt(p.w_[1], &id)) p.Fail("bad bone id");
            b.id = static_cast<int>(id);
            continue;
          } else if (k == "name") {
            if (p.w_.size() != 2) p.Fail("bone name must be one word");
            b.name = std::string(p.w_[1]);
            continue;
          } else if (k == "direction") {
            b.direction = p.Vec(1, "direction");
            have_dir = true;
            continue;
          } else if (k == "length") {
            b.length = p.Num(1, "length");
            if (b.length < 0) p.Fail("negative bone length");
            continue;
          } else if (k == "axis") {
            ax = p.Vec(1, "axis");
            if (p.w_.size() != 5 || !ParseAxisOrder(p.w_[4], &b.axis_order)) p.Fail("axis needs 3 angles and an order like XYZ");
            continue;
          } else if (k == "dof") {
            for (size_t i = 1; i < p.w_.size(); ++i) {
              Channel c;
              if (Lower(p.w_[i]) == "l") p.Fail("length dof 'l' is not supported");
              if (!ParseDof(p.w_[i], &c)) p.Fail("unknown dof '" + std::string(p.w_[i]) + "'");
              b.dofs.push_back(c);
            }
            if (b.dofs.size() > 6) p.Fail("more than 6 dofs");
            continue;
          } else if (k == "limits") {
            in_limits = true;
          } else if (k == "bodymass" || k == "cofmass") {
            continue;
          } else {
            p.Fail("unknown bone field '" + std::string(p.w_[0]) + "'");
          }
        }
        // Limit pairs "(lo hi)", possibly several on a line.
        std::string rest;
        for (size_t i = first; i < p.w_.size(); ++i) rest += std::string(p.w_[i]) + " ";
        for (char& c : rest)
          if (c == '(' || c == ')' || c == ',') c = ' ';
        std::vector<std::string_view> nums;
        SplitWhitespace(rest, &nums);
        if (nums.size() % 2) p.Fail("limits come in (low high) pairs");
        for (size_t i = 0; i < nums.size(); i += 2) {
          double lo, hi;
          if (!ParseLimit(nums[i], &lo) || !ParseLimit(nums[i + 1], &hi)) p.Fail("bad limit value");
          lim.emplace_back(lo, hi);
        }
      }
      if (b.name.empty()) p.Fail("bone without a name");
      if (b.name == "root") p.Fail("a bone cannot be named root");
      for (const AsfBone& o : bones)
        if (o.name == b.name) p.Fail("bone '" + b.name + "' defined twice");
      const double dn = b.direction.norm();
      if (!have_dir || dn == 0) {
        if (b.length > 0) p.Fail("bone '" + b.name + "' has no direction");
        b.direction = Eigen::Vector3d::UnitZ();
      } else {
        b.direction /= dn;
      }
      if (!lim.empty() && lim.size() != b.dofs.size())
        p.Fail("bone '" + b.name + "' has " + std::to_string(lim.size()) + " limits for " +
               std::to_string(b.dofs.size()) + " dofs");
      bones.push_back(std::move(b));
      raw_axis.push_back(ax);
      raw_limits.push_back(std::move(lim));
      more = p.Next();
    } else if (section == ":hierarchy") {
      if (key == "begin" || key == "end") {
        more = p.Next();
        continue;
      }
      std::vector<std::string> kids;
      for (size_t i = 1; i < p.w_.size(); ++i) kids.emplace_back(p.w_[i]);
      links.emplace_back(std::string(p.w_[0]), std::move(kids));
      link_lines.push_back(p.ln_);
      more = p.Next();
    } else if (section == ":skin" || section.empty()) {
      if (section.empty()) p.Fail("expected a :section keyword");
      more = p.Next();
    } else {
      more = p.Next();  // an unknown section: skipped
    }
  }
  if (!have_root) throw Error(path + ": no :root section");
  if (!have_order) a.root_order = {Channel::kXpos, Channel::kYpos, Channel::kZpos,
                                   Channel::kXrot, Channel::kYrot, Channel::kZrot};
  if (!have_hierarchy && !bones.empty()) throw Error(path + ": no :hierarchy section");
  const double ang = a.degrees ? kPi / 180.0 : 1.0;
  a.orientation = raw_orientation * ang;
  for (size_t i = 0; i < bones.size(); ++i) {
    bones[i].axis = raw_axis[i] * ang;
    for (size_t d = 0; d < raw_limits[i].size(); ++d) {
      auto l = raw_limits[i][d];
      if (IsRotation(bones[i].dofs[d])) l = {l.first * ang, l.second * ang};
      bones[i].limits.push_back(l);
    }
  }
  // Hierarchy: every bone exactly one parent, all reachable from the root.
  std::unordered_map<std::string, int> index;
  for (size_t i = 0; i < bones.size(); ++i) index[bones[i].name] = static_cast<int>(i);
  std::vector<int> parent(bones.size(), -2);  // -2: none yet, -1: root
  for (size_t l = 0; l < links.size(); ++l) {
    int par = -1;
    if (links[l].first != "root") {
      auto it = index.find(links[l].first);
      if (it == index.end())
        throw Error(AtLine(path, link_lines[l]) + "hierarchy names unknown bone '" + links[l].first + "'");
      par = it->second;
    }
    for (const std::string& k : links[l].second) {
      auto it = index.find(k);
      if (it == index.end())
        throw Error(AtLine(path, link_lines[l]) + "hierarchy names unknown bone '" + k + "'");
      if (parent[it->second] != -2)
        throw Error(AtLine(path, link_lines[l]) + "bone '" + k + "' has two parents");
      if (it->second == par) throw Error(AtLine(path, link_lines[l]) + "bone '" + k + "' is its own parent");
      parent[it->second] = par;
    }
  }
  // Breadth-first from the root: parents before children; what is left is unreachable.
  std::vector<int> order;
  std::vector<char> placed(bones.size(), 0);
  for (size_t i = 0; i < bones.size(); ++i)
    if (parent[i] == -1) order.push_back(static_cast<int>(i)), placed[i] = 1;
  for (size_t h = 0; h < order.size(); ++h)
    for (size_t i = 0; i < bones.size(); ++i)
      if (!placed[i] && parent[i] == order[h]) order.push_back(static_cast<int>(i)), placed[i] = 1;
  for (size_t i = 0; i < bones.size(); ++i)
    if (!placed[i])
      throw Error(path + ": bone '" + bones[i].name + "' is not connected to the root (" +
                  (parent[i] == -2 ? "no parent in :hierarchy" : "cycle in :hierarchy") + ")");
  std::vector<int> new_index(bones.size());
  for (size_t k = 0; k < order.size(); ++k) new_index[order[k]] = static_cast<int>(k);
  for (int old : order) {
    AsfBone b = bones[old];
    b.parent = parent[old] < 0 ? -1 : new_index[parent[old]];
    a.bones.push_back(std::move(b));
  }
  return a;
}

AsfSkeleton ReadAsf(const std::string& path) { return ParseAsf(ReadFile(path), path); }

AmcMotion ParseAmc(std::string_view text, const std::string& path, const AsfSkeleton& asf) {
  AmcMotion m;
  m.num_values = asf.num_values();
  const std::vector<int> first = asf.FirstValue();
  std::unordered_map<std::string_view, int> index;  // -1: root
  index["root"] = -1;
  for (size_t i = 0; i < asf.bones.size(); ++i) index[asf.bones[i].name] = static_cast<int>(i);
  double ang = asf.degrees ? kPi / 180.0 : 1.0;
  LineReader lr(text);
  std::string_view line;
  long ln = 0;
  std::vector<std::string_view> w;
  std::vector<char> seen(asf.bones.size() + 1, 0);
  long expect = 0;
  bool in_frame = false;
  std::vector<double> scale;  // per value: angle factor or 1
  scale.assign(size_t(m.num_values), 1.0);
  for (size_t i = 0; i < asf.root_order.size(); ++i)
    if (IsRotation(asf.root_order[i])) scale[i] = ang;
  for (size_t b = 0; b < asf.bones.size(); ++b)
    for (size_t d = 0; d < asf.bones[b].dofs.size(); ++d)
      if (IsRotation(asf.bones[b].dofs[d])) scale[first[b] + d] = ang;
  // A frame must give every bone that has dofs. In a :FULLY-SPECIFIED file (what every
  // writer we know says) a missing line is an error at the frame; otherwise the bone
  // keeps its previous frame's values (zero in the first frame).
  bool fully_specified = false;
  long frame_line = 0;
  auto check_frame = [&](bool at_end) {
    if (!in_frame) return;
    for (size_t b = 0; b <= asf.bones.size(); ++b) {
      const size_t n = b == 0 ? asf.root_order.size() : asf.bones[b - 1].dofs.size();
      if (n == 0 || seen[b]) continue;
      const std::string name = b == 0 ? std::string("root") : asf.bones[b - 1].name;
      if (fully_specified)
        throw Error(AtLine(path, frame_line) + "frame " + std::to_string(expect - 1) + " has no line for bone '" +
                    name + "'" + (at_end ? " (the file ends inside it)" : ""));
      if (m.num_frames < 2) continue;
      const size_t at = b == 0 ? 0 : size_t(first[b - 1]);
      double* cur = m.values.data() + size_t(m.num_frames - 1) * m.num_values + at;
      std::copy(cur - m.num_values, cur - m.num_values + n, cur);
    }
  };
  while (lr.Next(&line, &ln)) {
    const std::string_view t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    if (t[0] == ':') {
      const std::string k = Lower(t);
      if (k == ":fully-specified") fully_specified = true;
      if (k == ":degrees" || k == ":radians") {
        if (m.num_frames > 0) throw Error(AtLine(path, ln) + k + " after the first frame");
        ang = k == ":degrees" ? kPi / 180.0 : 1.0;
        for (size_t i = 0; i < asf.root_order.size(); ++i)
          if (IsRotation(asf.root_order[i])) scale[i] = ang;
        for (size_t b = 0; b < asf.bones.size(); ++b)
          for (size_t d = 0; d < asf.bones[b].dofs.size(); ++d)
            if (IsRotation(asf.bones[b].dofs[d])) scale[first[b] + d] = ang;
      }
      continue;  // :FULLY-SPECIFIED and others
    }
    SplitWhitespace(t, &w);
    long fno;
    if (w.size() == 1 && ParseInt(w[0], &fno)) {
      check_frame(false);
      frame_line = ln;
      if (m.num_frames > 0 && fno != expect)
        throw Error(AtLine(path, ln) + "frame " + std::to_string(fno) + " where " +
                    std::to_string(expect) + " was expected");
      if (m.num_frames == 0) m.first_frame = static_cast<int>(fno);
      if (m.num_frames >= 100000000) throw Error(AtLine(path, ln) + "too many frames");
      expect = fno + 1;
      ++m.num_frames;
      m.values.resize(m.values.size() + size_t(m.num_values), 0.0);
      std::fill(seen.begin(), seen.end(), 0);
      in_frame = true;
      continue;
    }
    if (!in_frame) throw Error(AtLine(path, ln) + "expected a frame number");
    auto it = index.find(w[0]);
    if (it == index.end()) throw Error(AtLine(path, ln) + "unknown bone '" + std::string(w[0]) + "'");
    const int b = it->second;
    if (seen[b + 1]++) throw Error(AtLine(path, ln) + "bone '" + std::string(w[0]) + "' twice in a frame");
    const size_t n = b < 0 ? asf.root_order.size() : asf.bones[b].dofs.size();
    const size_t at = b < 0 ? 0 : size_t(first[b]);
    if (w.size() - 1 != n)
      throw Error(AtLine(path, ln) + "bone '" + std::string(w[0]) + "' has " + std::to_string(w.size() - 1) +
                  " values for " + std::to_string(n) + " dofs");
    double* v = m.values.data() + size_t(m.num_frames - 1) * m.num_values + at;
    for (size_t i = 0; i < n; ++i) {
      if (!ParseDouble(w[i + 1], &v[i]))
        throw Error(AtLine(path, ln) + "bad number '" + std::string(w[i + 1]) + "'");
      v[i] *= scale[at + i];
    }
  }
  check_frame(true);
  return m;
}

AmcMotion ReadAmc(const std::string& path, const AsfSkeleton& asf) {
  return ParseAmc(ReadFile(path), path, asf);
}

// ---------------------------------------------------------------------------------
// Writers.

namespace {
void Num(std::string* s, double v, int prec = 10) {
  char buf[64];
  if (v == 0) v = 0;
  if (std::isinf(v)) {
    *s += v > 0 ? "inf" : "-inf";
    return;
  }
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::general, prec);
  s->append(buf, r.ptr);
}
}  // namespace

std::string AsfToString(const AsfSkeleton& a) {
  const double ang = a.degrees ? 180.0 / kPi : 1.0;
  std::string s = "# ASF written by mocap\n:version " + a.version + "\n:name " +
                  (a.name.empty() ? std::string("mocap") : a.name) + "\n:units\n  mass ";
  Num(&s, a.mass);
  s += "\n  length ";
  Num(&s, a.length_unit);
  s += std::string("\n  angle ") + (a.degrees ? "deg" : "rad") + "\n";
  if (!a.documentation.empty()) {
    s += ":documentation\n";
    LineReader lr(a.documentation);
    std::string_view l;
    long n;
    while (lr.Next(&l, &n)) s += "  " + std::string(l) + "\n";
  }
  s += ":root\n  order";
  for (Channel c : a.root_order) s += " " + DofName(c, true);
  s += "\n  axis " + AxisOrderName(a.root_axis) + "\n  position";
  for (int i = 0; i < 3; ++i) s += " ", Num(&s, a.position[i]);
  s += "\n  orientation";
  for (int i = 0; i < 3; ++i) s += " ", Num(&s, a.orientation[i] * ang);
  s += "\n:bonedata\n";
  for (size_t i = 0; i < a.bones.size(); ++i) {
    const AsfBone& b = a.bones[i];
    s += "  begin\n    id " + std::to_string(b.id > 0 ? b.id : int(i) + 1) + "\n    name " + b.name +
         "\n    direction";
    for (int k = 0; k < 3; ++k) s += " ", Num(&s, b.direction[k]);
    s += "\n    length ";
    Num(&s, b.length);
    s += "\n    axis";
    for (int k = 0; k < 3; ++k) s += " ", Num(&s, b.axis[k] * ang);
    s += " " + AxisOrderName(b.axis_order) + "\n";
    if (!b.dofs.empty()) {
      s += "    dof";
      for (Channel c : b.dofs) s += " " + DofName(c, false);
      s += "\n";
    }
    for (size_t d = 0; d < b.limits.size() && d < b.dofs.size(); ++d) {
      s += d == 0 ? "    limits (" : "           (";
      const double f = IsRotation(b.dofs[d]) ? ang : 1.0;
      Num(&s, b.limits[d].first * f);
      s += " ";
      Num(&s, b.limits[d].second * f);
      s += ")\n";
    }
    s += "  end\n";
  }
  s += ":hierarchy\n  begin\n";
  for (int par = -1; par < static_cast<int>(a.bones.size()); ++par) {
    std::string kids;
    for (const AsfBone& b : a.bones)
      if (b.parent == par) kids += " " + b.name;
    if (!kids.empty()) s += "    " + (par < 0 ? std::string("root") : a.bones[par].name) + kids + "\n";
  }
  s += "  end\n";
  return s;
}

std::string AmcToString(const AsfSkeleton& a, const AmcMotion& m, int precision) {
  if (m.num_values != a.num_values() || m.values.size() != size_t(m.num_frames) * m.num_values)
    throw Error("AMC writer: motion does not match the skeleton's dofs");
  const double ang = a.degrees ? 180.0 / kPi : 1.0;
  const std::vector<int> first = a.FirstValue();
  std::string s = "# AMC written by mocap\n:FULLY-SPECIFIED\n";
  s += a.degrees ? ":DEGREES\n" : ":RADIANS\n";
  s.reserve(s.size() + m.values.size() * size_t(precision + 3) + size_t(m.num_frames) * a.bones.size() * 10);
  for (int f = 0; f < m.num_frames; ++f) {
    const double* v = m.frame(f);
    s += std::to_string(m.first_frame + f) + "\nroot";
    for (size_t i = 0; i < a.root_order.size(); ++i)
      s += " ", Num(&s, v[i] * (IsRotation(a.root_order[i]) ? ang : 1.0), precision);
    s += "\n";
    for (size_t b = 0; b < a.bones.size(); ++b) {
      if (a.bones[b].dofs.empty()) continue;
      s += a.bones[b].name;
      for (size_t d = 0; d < a.bones[b].dofs.size(); ++d)
        s += " ", Num(&s, v[first[b] + d] * (IsRotation(a.bones[b].dofs[d]) ? ang : 1.0), precision);
      s += "\n";
    }
  }
  return s;
}

void WriteAsf(const std::string& path, const AsfSkeleton& asf) { WriteFileAtomic(path, AsfToString(asf)); }
void WriteAmc(const std::string& path, const AsfSkeleton& asf, const AmcMotion& amc, int precision) {
  WriteFileAtomic(path, AmcToString(asf, amc, precision));
}

// ---------------------------------------------------------------------------------
// Forward kinematics and conversions.

namespace {
// Motion rotation and translation of a dof list (rotations applied in listed order).
void DofTransform(const std::vector<Channel>& dofs, const double* v, Eigen::Matrix3d* M,
                  Eigen::Vector3d* t) {
  M->setIdentity();
  t->setZero();
  for (size_t i = 0; i < dofs.size(); ++i) {
    if (IsRotation(dofs[i])) *M = AxisRotation(ChannelAxis(dofs[i]), v[i]) * *M;
    else (*t)[ChannelAxis(dofs[i])] += v[i];
  }
}
}  // namespace

void AsfForwardKinematics(const AsfSkeleton& a, const double* v, std::vector<Eigen::Matrix3d>* R,
                          std::vector<Eigen::Vector3d>* tip) {
  R->resize(a.bones.size() + 1);
  tip->resize(a.bones.size() + 1);
  Eigen::Matrix3d M;
  Eigen::Vector3d t;
  DofTransform(a.root_order, v, &M, &t);
  const Eigen::Matrix3d C = AxisMatrix(a.orientation, a.root_axis);
  (*R)[0] = C * M * C.transpose();
  (*tip)[0] = a.position + t;
  const std::vector<int> first = a.FirstValue();
  for (size_t i = 0; i < a.bones.size(); ++i) {
    const AsfBone& b = a.bones[i];
    const size_t p = size_t(b.parent + 1);
    DofTransform(b.dofs, v + first[i], &M, &t);
    const Eigen::Matrix3d Cb = AxisMatrix(b.axis, b.axis_order);
    (*R)[i + 1] = (*R)[p] * Cb * M * Cb.transpose();
    (*tip)[i + 1] = (*tip)[p] + (*R)[i + 1] * (b.length * b.direction + Cb * t);
  }
}

namespace {
AxisMap FileFromWorld(char up) { return up == 'Z' ? AxisMap::Identity() : AxisMap::ZupToYup(); }
double MetresPerUnit(const AsfConvertOptions& o, double length_unit) {
  if (o.metres_per_unit > 0) return o.metres_per_unit;
  return 0.0254 / length_unit;
}
bool HasTranslation(const std::vector<Channel>& d) {
  return std::any_of(d.begin(), d.end(), [](Channel c) { return !IsRotation(c); });
}
}  // namespace

void AsfAmcToMotion(const AsfSkeleton& a, const AmcMotion& amc, const AsfConvertOptions& opt,
                    Skeleton* skel, Motion* motion) {
  if (amc.num_values != a.num_values()) throw Error("ASF/AMC: motion does not match the skeleton");
  const EulerOrder order = opt.order.value_or(EulerOrder::kZYX);
  const auto order_axes = EulerAxes(order);
  const int nb = static_cast<int>(a.bones.size());
  const std::vector<int> first = a.FirstValue();
  // How each joint's channels come from the AMC values.
  enum class Kind { kExact, kEuler, kNone };
  struct Plan {
    Kind rot = Kind::kNone;
    std::vector<int> rot_src;  // kExact: AMC value index per rotation channel
    int pos_from = -2;         // parent bone whose translation dofs feed this joint (-2: none)
  };
  Skeleton s;
  std::vector<Plan> plan;
  std::vector<int> joint_of(size_t(nb), -1);
  std::vector<Eigen::Matrix3d> Cb(static_cast<size_t>(nb));
  for (int i = 0; i < nb; ++i) Cb[i] = AxisMatrix(a.bones[i].axis, a.bones[i].axis_order);
  const Eigen::Matrix3d Cr = AxisMatrix(a.orientation, a.root_axis);

  auto add_rotation = [&](Joint* j, Plan* pl, const std::vector<Channel>& dofs, int base,
                          const Eigen::Matrix3d& C) {
    std::vector<int> rot;
    for (size_t d = 0; d < dofs.size(); ++d)
      if (IsRotation(dofs[d])) rot.push_back(static_cast<int>(d));
    if (rot.empty()) return;
    if (NearIdentity(C)) {
      // Same rotation as a product of the dofs: keep the values, reversed (row -> column form).
      pl->rot = Kind::kExact;
      for (auto it = rot.rbegin(); it != rot.rend(); ++it) {
        j->channels.push_back(dofs[*it]);
        pl->rot_src.push_back(base + *it);
      }
    } else {
      pl->rot = Kind::kEuler;
      for (int ax : order_axes) j->channels.push_back(static_cast<Channel>(3 + ax));
    }
  };

  {  // The root joint.
    Joint j;
    j.name = "root";
    j.offset = a.position;
    Plan pl;
    for (size_t i = 0; i < a.root_order.size(); ++i)
      if (!IsRotation(a.root_order[i])) {
        j.channels.push_back(a.root_order[i]);
        pl.rot_src.push_back(static_cast<int>(i));  // position sources first, see below
      }
    std::vector<int> pos_src = pl.rot_src;
    pl.rot_src.clear();
    add_rotation(&j, &pl, a.root_order, 0, Cr);
    s.Add(j);
    // Root positions are exact copies; record them as the plan's leading sources.
    pl.rot_src.insert(pl.rot_src.begin(), pos_src.begin(), pos_src.end());
    plan.push_back(pl);
  }
  auto add_joint = [&](const std::string& name, int parent_joint, int parent_bone, bool tip_of_leaf,
                       int bone) {
    Joint j;
    j.name = name;
    j.parent = parent_joint;
    if (parent_bone >= 0) j.offset = a.bones[parent_bone].length * a.bones[parent_bone].direction;
    Plan pl;
    if (parent_bone >= 0 && HasTranslation(a.bones[parent_bone].dofs)) {
      pl.pos_from = parent_bone;
      j.channels = {Channel::kXpos, Channel::kYpos, Channel::kZpos};
    }
    if (!tip_of_leaf) add_rotation(&j, &pl, a.bones[bone].dofs, first[bone], Cb[bone]);
    j.end_site = tip_of_leaf && j.channels.empty();
    const int idx = s.Add(j);
    plan.push_back(pl);
    return idx;
  };
  for (int i = 0; i < nb; ++i) {
    const AsfBone& b = a.bones[i];
    const int pj = b.parent < 0 ? 0 : joint_of[b.parent];
    joint_of[i] = add_joint(b.name, pj, b.parent, false, i);
  }
  // Leaf bones end in an End Site at their tip.
  std::vector<char> has_child(size_t(nb), 0);
  for (const AsfBone& b : a.bones)
    if (b.parent >= 0) has_child[b.parent] = 1;
  // Joints must stay parents-first: tips are appended after all bone joints.
  for (int i = 0; i < nb; ++i)
    if (!has_child[i]) add_joint(a.bones[i].name + "_End", joint_of[i], i, true, i);
  s.Finalize();

  std::vector<int> bone_of(s.joints.size(), -1);
  for (int i = 0; i < nb; ++i) bone_of[joint_of[i]] = i;
  Motion m;
  m.frame_time = amc.frame_time;
  m.Resize(amc.num_frames, s.num_channels());
  std::vector<Eigen::Vector3d> prev(s.joints.size(), Eigen::Vector3d::Zero());
  for (int f = 0; f < amc.num_frames; ++f) {
    const double* v = amc.frame(f);
    double* o = m.frame(f);
    for (size_t ji = 0; ji < s.joints.size(); ++ji) {
      const Joint& j = s.joints[ji];
      const Plan& pl = plan[ji];
      int c = j.first_channel;
      const int bone = bone_of[ji];
      if (ji == 0) {
        // Root: positions then rotations, sources recorded in rot_src in channel order.
        if (pl.rot == Kind::kEuler) {
          size_t k = 0;
          for (; k < j.channels.size() && !IsRotation(j.channels[k]); ++k) o[c + k] = v[pl.rot_src[k]];
          Eigen::Matrix3d M;
          Eigen::Vector3d t;
          DofTransform(a.root_order, v, &M, &t);
          const Eigen::Matrix3d Q = Cr * M * Cr.transpose();
          const Eigen::Vector3d e = f == 0 ? MatrixToEuler(Q, order) : MatrixToEulerNear(Q, order, prev[0]);
          prev[0] = e;
          for (int i = 0; i < 3; ++i) o[c + k + i] = e[i];
        } else {
          for (size_t k = 0; k < j.channels.size(); ++k) o[c + k] = v[pl.rot_src[k]];
        }
        continue;
      }
      if (pl.pos_from >= 0) {
        const AsfBone& pb = a.bones[pl.pos_from];
        Eigen::Matrix3d M;
        Eigen::Vector3d t;
        DofTransform(pb.dofs, v + first[pl.pos_from], &M, &t);
        const Eigen::Vector3d ct = Cb[pl.pos_from] * t;
        for (int i = 0; i < 3; ++i) o[c++] = ct[i];
      }
      if (pl.rot == Kind::kExact) {
        for (int src : pl.rot_src) o[c++] = v[src];
      } else if (pl.rot == Kind::kEuler) {
        Eigen::Matrix3d M;
        Eigen::Vector3d t;
        DofTransform(a.bones[bone].dofs, v + first[bone], &M, &t);
        const Eigen::Matrix3d Q = Cb[bone] * M * Cb[bone].transpose();
        const Eigen::Vector3d e = f == 0 ? MatrixToEuler(Q, order) : MatrixToEulerNear(Q, order, prev[ji]);
        prev[ji] = e;
        for (int i = 0; i < 3; ++i) o[c++] = e[i];
      }
    }
  }
  // Limits survive where the channels are the dofs themselves.
  for (int i = 0; i < nb; ++i) {
    const AsfBone& b = a.bones[i];
    Joint& j = s.joints[joint_of[i]];
    if (b.limits.empty() || plan[joint_of[i]].rot != Kind::kExact || plan[joint_of[i]].pos_from >= 0) continue;
    for (int src : plan[joint_of[i]].rot_src) j.limits.push_back(b.limits[src - first[i]]);
  }
  ChangeAxes(FileFromWorld(opt.up).Inverse(), MetresPerUnit(opt, a.length_unit), &s, &m);
  *skel = std::move(s);
  *motion = std::move(m);
}

std::string AsfBesideAmc(const std::string& amc) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path same(amc);
  same.replace_extension(".asf");
  if (fs::is_regular_file(same, ec)) return same.string();
  const fs::path dir = fs::path(amc).parent_path().empty() ? fs::path(".") : fs::path(amc).parent_path();
  std::string found;
  for (const auto& d : fs::directory_iterator(dir, ec)) {
    std::string e = d.path().extension().string();
    for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (!d.is_regular_file(ec) || e != ".asf") continue;
    if (!found.empty()) return "";  // several: which one is not ours to guess
    found = d.path().string();
  }
  return found;
}

void WarnOfAmcRate(const std::string& path, double frame_time) {
  if (SameFrameTime(frame_time, 1.0 / 120)) return;
  char rate[32];
  std::snprintf(rate, sizeof(rate), "%.6g", 1.0 / frame_time);
  Warn(path + ": AMC files carry no frame rate and are read as 120 Hz; this motion is " + rate +
       " Hz (read it back with --amc-fps " + rate + ")");
}

namespace {
// Angles for rotation dofs `axes` (applied in that order, column form: M = R(a0) R(a1)..)
// that give M, nearest to `prev` (same length) when given. False when an axis repeats.
bool SolveDofAngles(const Eigen::Matrix3d& M, const std::vector<int>& axes, const double* prev,
                    std::vector<double>* out) {
  std::array<int, 3> full{};
  size_t n = 0;
  for (int ax : axes) {
    if (std::find(full.begin(), full.begin() + long(n), ax) != full.begin() + long(n)) return false;
    full[n++] = ax;
  }
  for (int ax = 0; ax < 3 && n < 3; ++ax)
    if (std::find(full.begin(), full.begin() + long(n), ax) == full.begin() + long(n)) full[n++] = ax;
  EulerOrder order;
  if (!EulerOrderFromAxes(full[0], full[1], full[2], &order)) return false;
  Eigen::Vector3d e;
  if (prev) {
    Eigen::Vector3d near = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < axes.size(); ++k) near[long(k)] = prev[k];
    e = MatrixToEulerNear(M, order, near);
  } else {
    e = MatrixToEuler(M, order);
  }
  // The axes the bone lacks take what the rotation has about them: dropped.
  out->assign(e.data(), e.data() + axes.size());
  return true;
}
}  // namespace

bool MotionToAmcOfAsf(const AsfSkeleton& a, const Skeleton& skel_in, const Motion& motion_in,
                      const AsfConvertOptions& opt, AmcMotion* amc, std::string* why) {
  const auto fail = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  // The skeleton AsfAmcToMotion makes of this ASF, to check that the motion is of it.
  Skeleton ref;
  {
    AmcMotion none;
    none.num_values = a.num_values();
    Motion unused;
    AsfAmcToMotion(a, none, opt, &ref, &unused);
  }
  if (skel_in.num_joints() != ref.num_joints()) return fail("the skeleton is not the ASF's (joint count)");
  for (int j = 0; j < ref.num_joints(); ++j)
    if (skel_in.joints[size_t(j)].name != ref.joints[size_t(j)].name ||
        skel_in.joints[size_t(j)].channels != ref.joints[size_t(j)].channels)
      return fail("the skeleton is not the ASF's (joint " + ref.joints[size_t(j)].name + ")");
  if (motion_in.num_channels != ref.num_channels()) return fail("the motion does not match the skeleton");
  // Back to the file's axes and length units, where the plan of AsfAmcToMotion holds.
  Skeleton s = skel_in;
  Motion m = motion_in;
  ChangeAxes(FileFromWorld(opt.up), 1.0 / MetresPerUnit(opt, a.length_unit), &s, &m);
  const EulerOrder order = opt.order.value_or(EulerOrder::kZYX);
  const int nb = static_cast<int>(a.bones.size());
  const std::vector<int> first = a.FirstValue();
  AmcMotion out;
  out.frame_time = m.frame_time;
  out.num_frames = m.num_frames;
  out.num_values = a.num_values();
  out.values.assign(size_t(out.num_frames) * out.num_values, 0.0);
  // Rotation dofs of a dof list, in column order (the channels AsfAmcToMotion makes).
  const auto rotation_dofs = [](const std::vector<Channel>& dofs) {
    std::vector<int> idx;
    for (size_t d = 0; d < dofs.size(); ++d)
      if (IsRotation(dofs[d])) idx.push_back(int(d));
    std::reverse(idx.begin(), idx.end());
    return idx;
  };
  // Solves dofs `dofs` (values at v) for the rotation `Q` seen through the axis C.
  const auto put_rotation = [&](const std::vector<Channel>& dofs, const Eigen::Matrix3d& C, const double* ch,
                                double* v, const double* prev_v) {
    const std::vector<int> rot = rotation_dofs(dofs);
    if (rot.empty()) return true;
    if (NearIdentity(C)) {  // the channels are the dofs, reversed
      for (size_t k = 0; k < rot.size(); ++k) v[rot[k]] = ch[k];
      return true;
    }
    const Eigen::Matrix3d Q = EulerToMatrix(Eigen::Vector3d(ch[0], ch[1], ch[2]), order);
    const Eigen::Matrix3d M = C.transpose() * Q * C;
    std::vector<int> axes;
    for (int d : rot) axes.push_back(ChannelAxis(dofs[size_t(d)]));
    std::vector<double> prev, got;
    if (prev_v)
      for (int d : rot) prev.push_back(prev_v[d]);
    if (!SolveDofAngles(M, axes, prev_v ? prev.data() : nullptr, &got)) return false;
    for (size_t k = 0; k < rot.size(); ++k) v[rot[k]] = got[k];
    return true;
  };
  const auto put_translation = [&](const std::vector<Channel>& dofs, const Eigen::Matrix3d& C, const double* ch,
                                   double* v) {
    const Eigen::Vector3d t = C.transpose() * Eigen::Vector3d(ch[0], ch[1], ch[2]);
    std::array<int, 3> seen{};
    for (size_t d = 0; d < dofs.size(); ++d)
      if (!IsRotation(dofs[d])) {
        const int ax = ChannelAxis(dofs[d]);
        if (seen[size_t(ax)]++) return false;
        v[d] = t[ax];
      }
    return true;
  };
  const Eigen::Matrix3d Cr = AxisMatrix(a.orientation, a.root_axis);
  for (int f = 0; f < m.num_frames; ++f) {
    const double* o = m.frame(f);
    double* v = out.frame(f);
    const double* pv = f > 0 ? out.frame(f - 1) : nullptr;
    // The root: positions as they are, then its rotation.
    const Joint& R = s.joints[0];
    size_t k = 0;
    for (size_t d = 0; d < a.root_order.size(); ++d)
      if (!IsRotation(a.root_order[d])) v[d] = o[R.first_channel + int(k++)];
    if (!put_rotation(a.root_order, Cr, o + R.first_channel + k, v, pv))
      return fail("the root's rotation dofs repeat an axis");
    for (int i = 0; i < nb; ++i) {
      const AsfBone& b = a.bones[size_t(i)];
      const Joint& J = s.joints[size_t(i + 1)];  // bone joints follow the root in bone order
      int c = J.first_channel;
      if (b.parent >= 0 && HasTranslation(a.bones[size_t(b.parent)].dofs)) {
        const AsfBone& pb = a.bones[size_t(b.parent)];
        if (!put_translation(pb.dofs, AxisMatrix(pb.axis, pb.axis_order), o + c, v + first[size_t(b.parent)]))
          return fail("bone " + pb.name + ": its translation dofs repeat an axis");
        c += 3;
      }
      if (!put_rotation(b.dofs, AxisMatrix(b.axis, b.axis_order), o + c, v + first[size_t(i)],
                        pv ? pv + first[size_t(i)] : nullptr))
        return fail("bone " + b.name + ": its rotation dofs repeat an axis");
    }
    // Leaf bones' translation dofs live on their tip joints.
    std::vector<char> has_child(size_t(nb), 0);
    for (const AsfBone& b : a.bones)
      if (b.parent >= 0) has_child[size_t(b.parent)] = 1;
    int tip = nb + 1;
    for (int i = 0; i < nb; ++i) {
      if (has_child[size_t(i)]) continue;
      const Joint& T = s.joints[size_t(tip++)];
      if (!HasTranslation(a.bones[size_t(i)].dofs)) continue;
      if (!put_translation(a.bones[size_t(i)].dofs, AxisMatrix(a.bones[size_t(i)].axis, a.bones[size_t(i)].axis_order),
                           o + T.first_channel, v + first[size_t(i)]))
        return fail("bone " + a.bones[size_t(i)].name + ": its translation dofs repeat an axis");
    }
  }
  *amc = std::move(out);
  return true;
}

void MotionToAsfAmc(const Skeleton& skel_in, const Motion& motion_in, const AsfConvertOptions& opt,
                    AsfSkeleton* out_asf, AmcMotion* out_amc) {
  if (motion_in.num_channels != skel_in.num_channels() ||
      motion_in.values.size() != size_t(motion_in.num_frames) * motion_in.num_channels)
    throw Error("ASF/AMC writer: motion does not match the skeleton's channels");
  if (!(opt.length_unit > 0)) throw Error("ASF/AMC writer: length multiplier must be positive");
  Skeleton skel = skel_in;
  Motion motion = motion_in;
  ChangeAxes(FileFromWorld(opt.up), 1.0 / MetresPerUnit(opt, opt.length_unit), &skel, &motion);
  const int nj = skel.num_joints();
  int root = -1;
  for (int i = 0; i < nj; ++i)
    if (skel.joints[i].parent < 0) {
      if (root >= 0) throw Error("ASF/AMC writer: the skeleton has more than one root");
      root = i;
    }
  if (root < 0) throw Error("ASF/AMC writer: the skeleton has no root");
  std::vector<std::vector<int>> kids(static_cast<size_t>(nj));
  for (int i = 0; i < nj; ++i)
    if (skel.joints[i].parent >= 0) kids[skel.joints[i].parent].push_back(i);

  AsfSkeleton a;
  a.length_unit = opt.length_unit;
  a.degrees = true;
  // Sources of every AMC value: a channel index of the motion.
  std::vector<int> src;
  const Joint& R = skel.joints[root];
  a.position = R.offset;
  std::vector<int> rot_idx;
  for (size_t c = 0; c < R.channels.size(); ++c) {
    if (IsRotation(R.channels[c])) rot_idx.push_back(static_cast<int>(c));
    else a.root_order.push_back(R.channels[c]), src.push_back(R.first_channel + int(c));
  }
  for (auto it = rot_idx.rbegin(); it != rot_idx.rend(); ++it)
    a.root_order.push_back(R.channels[*it]), src.push_back(R.first_channel + *it);
  if (rot_idx.size() == 3) {
    std::array<int, 3> ax{ChannelAxis(R.channels[rot_idx[2]]), ChannelAxis(R.channels[rot_idx[1]]),
                          ChannelAxis(R.channels[rot_idx[0]])};
    if (ax[0] != ax[1] && ax[1] != ax[2] && ax[0] != ax[2]) a.root_axis = ax;
  }
  std::vector<std::string> used = {"root"};
  auto unique_name = [&](std::string n) {
    for (char& ch : n)
      if (ch == ' ' || ch == '\t' || ch == '(' || ch == ')' || ch == '#' || ch == ':') ch = '_';
    if (n.empty()) n = "bone";
    std::string u = n;
    for (int k = 2; std::find(used.begin(), used.end(), u) != used.end(); ++k) u = n + "_" + std::to_string(k);
    used.push_back(u);
    return u;
  };
  // bone_at[j]: the bone whose tip is joint j (-1: the root itself).
  std::vector<int> bone_at(size_t(nj), -2);
  bone_at[root] = -1;
  // Joints in parents-first order (the skeleton stores them so, but be safe).
  std::vector<int> queue = {root};
  for (size_t h = 0; h < queue.size(); ++h)
    for (int k : kids[queue[h]]) queue.push_back(k);
  if (static_cast<int>(queue.size()) != nj) throw Error("ASF/AMC writer: joints unreachable from the root");
  for (int J : queue) {
    const Joint& jt = skel.joints[J];
    if (jt.end_site && kids[J].empty() && J != root) continue;  // the tip of its parent's bone
    // Groups of children sharing an offset and having no position channels.
    struct Group {
      Eigen::Vector3d offset;
      std::vector<int> members;
      int translated = -1;  // the one child with position channels
    };
    std::vector<Group> groups;
    for (int K : kids[J]) {
      const Joint& kj = skel.joints[K];
      const bool has_pos = std::any_of(kj.channels.begin(), kj.channels.end(), [](Channel c) { return !IsRotation(c); });
      bool placed = false;
      if (!has_pos)
        for (Group& g : groups)
          if (g.translated < 0 && (g.offset - kj.offset).norm() <= 1e-12 * (1 + kj.offset.norm())) {
            g.members.push_back(K);
            placed = true;
            break;
          }
      if (!placed) groups.push_back({kj.offset, {K}, has_pos ? K : -1});
    }
    if (groups.empty() && J != root) groups.push_back({Eigen::Vector3d::Zero(), {}, -1});
    const int parent_bone = bone_at[J];
    for (size_t g = 0; g < groups.size(); ++g) {
      const Group& G = groups[g];
      if (J == root && G.translated < 0 && G.offset.norm() == 0) {
        for (int K : G.members) bone_at[K] = -1;  // hangs off the root directly
        continue;
      }
      AsfBone b;
      b.name = unique_name(g == 0 && J != root ? jt.name : jt.name + "_" + skel.joints[G.members[0]].name);
      b.id = static_cast<int>(a.bones.size()) + 1;
      b.parent = parent_bone;
      b.length = G.offset.norm();
      b.direction = b.length > 0 ? Eigen::Vector3d(G.offset / b.length) : Eigen::Vector3d::UnitZ();
      // Rotation dofs: the joint's own rotation (the root's is in :root).
      if (J != root) {
        std::vector<int> r;
        for (size_t c = 0; c < jt.channels.size(); ++c)
          if (IsRotation(jt.channels[c])) r.push_back(static_cast<int>(c));
        const bool lim = jt.limits.size() == jt.channels.size();
        for (auto it = r.rbegin(); it != r.rend(); ++it) {
          b.dofs.push_back(jt.channels[*it]);
          src.push_back(jt.first_channel + *it);
          if (lim) b.limits.push_back(jt.limits[*it]);
        }
      }
      if (G.translated >= 0) {
        const Joint& kj = skel.joints[G.translated];
        for (size_t c = 0; c < kj.channels.size(); ++c)
          if (!IsRotation(kj.channels[c])) {
            b.dofs.push_back(kj.channels[c]);
            src.push_back(kj.first_channel + int(c));
            if (!b.limits.empty()) b.limits.emplace_back(-kInf, kInf);
          }
      }
      if (b.limits.size() != b.dofs.size()) b.limits.clear();
      const int bi = static_cast<int>(a.bones.size());
      a.bones.push_back(std::move(b));
      for (int K : G.members) bone_at[K] = bi;
    }
  }
  AmcMotion m;
  m.frame_time = motion.frame_time;
  m.num_frames = motion.num_frames;
  m.num_values = static_cast<int>(src.size());
  m.values.resize(size_t(m.num_frames) * m.num_values);
  for (int f = 0; f < m.num_frames; ++f) {
    const double* v = motion.frame(f);
    double* o = m.values.data() + size_t(f) * m.num_values;
    for (size_t i = 0; i < src.size(); ++i) o[i] = v[src[i]];
  }
  *out_asf = std::move(a);
  *out_amc = std::move(m);
}

}  // namespace mocap
