// BVH parser and writer. The hierarchy is read line by line with line numbers; the
// motion block with from_chars straight over the buffer, converting units on the fly.
// The writer walks the hierarchy depth first, so joints may be stored in any order
// that puts parents first.
#include "formats/bvh.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "core/error.h"
#include "core/fileio.h"
#include "formats/text.h"

namespace mocap {

namespace {

inline bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

// Plain decimals ("-12.3456") of at most 15 digits: the digits form an exact integer
// m < 2^53 and m / 10^k is one correctly rounded division (Clinger's fast path), so
// the result equals from_chars'. Anything else (exponents, long mantissas, junk)
// returns nullptr and goes to from_chars.
const char* FastDecimal(const char* b, const char* e, double* out) {
  static constexpr double kPow10[] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8,
                                      1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
  const char* q = b;
  const bool neg = q < e && *q == '-';
  if (neg) ++q;
  uint64_t m = 0;
  int digits = 0, frac = 0;
  while (q < e && unsigned(*q - '0') < 10) {
    m = m * 10 + unsigned(*q++ - '0');
    ++digits;
  }
  if (q < e && *q == '.') {
    ++q;
    while (q < e && unsigned(*q - '0') < 10) {
      m = m * 10 + unsigned(*q++ - '0');
      ++digits;
      ++frac;
    }
  }
  if (digits == 0 || digits > 15 || (q < e && !IsBlank(*q))) return nullptr;
  const double x = static_cast<double>(m) / kPow10[frac];
  *out = neg ? -x : x;
  return q;
}

AxisMap FileFromWorld(char up) { return up == 'Z' ? AxisMap::Identity() : AxisMap::ZupToYup(); }

class HierarchyParser {
 public:
  HierarchyParser(std::string_view text, const std::string& path) : lines_(text), path_(path) {}

  // Reads the next non-empty line split into words; false at the end of the text.
  bool NextLine() {
    std::string_view l;
    while (lines_.Next(&l, &lineno_)) {
      line_ = Trim(l);
      if (line_.empty()) continue;
      SplitWhitespace(line_, &words_);
      return true;
    }
    return false;
  }
  [[noreturn]] void Fail(const std::string& msg) const { throw Error(AtLine(path_, lineno_) + msg); }
  std::string RestAfterKeyword() const {
    std::string_view r = Trim(line_.substr(words_[0].size()));
    return std::string(r);
  }
  // "JOINT name {" on one line: take the brace as if it were on the next line.
  bool pending_brace_ = false;
  bool NextIsBrace() {
    if (pending_brace_) {
      pending_brace_ = false;
      return true;
    }
    return NextLine() && words_.size() == 1 && words_[0] == "{";
  }

  void ParseJoint(Skeleton* s, int parent, bool end_site, int depth) {
    if (depth > 1000) Fail("hierarchy nested too deeply");
    Joint j;
    j.parent = parent;
    j.end_site = end_site;
    if (words_.size() > 1 && words_.back() == "{") {
      pending_brace_ = true;
      line_ = Trim(line_.substr(0, line_.size() - 1));
    }
    j.name = end_site ? s->joints[parent].name + "_End" : RestAfterKeyword();
    if (!end_site && j.name.empty()) Fail("joint without a name");
    if (!NextIsBrace()) Fail("expected '{'");
    bool have_offset = false, have_channels = false;
    int index = -1;
    while (true) {
      if (!NextLine()) Fail("unexpected end of file inside joint '" + j.name + "'");
      const std::string_view w = words_[0];
      if (w == "OFFSET") {
        if (have_offset) Fail("second OFFSET in joint '" + j.name + "'");
        if (words_.size() != 4) Fail("OFFSET needs 3 numbers");
        for (int i = 0; i < 3; ++i)
          if (!ParseDouble(words_[i + 1], &j.offset[i])) Fail("bad number in OFFSET");
        have_offset = true;
      } else if (w == "CHANNELS") {
        if (end_site) Fail("End Site cannot have channels");
        long n;
        if (have_channels) Fail("second CHANNELS line in joint '" + j.name + "'");
        if (words_.size() < 2 || !ParseInt(words_[1], &n) || n < 0 || n > 6)
          Fail("CHANNELS needs a count from 0 to 6");
        if (static_cast<long>(words_.size()) != n + 2) Fail("CHANNELS count does not match the names");
        for (long i = 0; i < n; ++i) {
          Channel c;
          if (!ParseChannelName(std::string(words_[i + 2]), &c))
            Fail("unknown channel '" + std::string(words_[i + 2]) + "'");
          j.channels.push_back(c);
        }
        have_channels = true;
      } else if (w == "JOINT" || w == "End" || w == "}" || w == "ROOT") {
        if (w == "ROOT") Fail("ROOT inside a joint");
        if (index < 0) {
          if (!have_offset) Fail("joint '" + j.name + "' has no OFFSET");
          (void)have_channels;
          index = s->Add(j);
        }
        if (w == "}") return;
        if (end_site) Fail("End Site cannot have children");
        if (w == "End") {
          if (words_.size() < 2 || words_[1] != "Site") Fail("expected 'End Site'");
          ParseJoint(s, index, true, depth + 1);
        } else {
          ParseJoint(s, index, false, depth + 1);
        }
      } else {
        Fail("unexpected '" + std::string(w) + "' in joint '" + j.name + "'");
      }
    }
  }

  LineReader lines_;
  const std::string& path_;
  long lineno_ = 0;
  std::string_view line_;
  std::vector<std::string_view> words_;
};

}  // namespace

BvhFile ParseBvh(std::string_view text, const std::string& path, const BvhOptions& opt) {
  if (!(opt.file_units_per_metre > 0) || !std::isfinite(opt.file_units_per_metre))
    throw Error(path + ": file units per metre must be positive");
  if (StartsWith(text, "\xEF\xBB\xBF")) text.remove_prefix(3);  // UTF-8 byte order mark
  BvhFile out;
  HierarchyParser p(text, path);
  if (!p.NextLine() || p.words_[0] != "HIERARCHY") p.Fail("expected HIERARCHY");
  if (!p.NextLine()) p.Fail("unexpected end of file");
  while (p.words_[0] == "ROOT") {
    p.ParseJoint(&out.skeleton, -1, false, 0);
    if (!p.NextLine()) p.Fail("missing MOTION section");
  }
  if (out.skeleton.joints.empty()) p.Fail("expected ROOT");
  if (p.words_[0] != "MOTION") p.Fail("expected MOTION");
  // "Frames: N" and "Frame Time: T", however the blanks fall ("Frames:\t10", "Frames:10").
  auto value_after = [&](std::string_view key) -> std::string_view {
    if (!StartsWith(p.line_, key)) return {};
    return Trim(p.line_.substr(key.size()));
  };
  if (!p.NextLine()) p.Fail("expected 'Frames: N'");
  const long frames_line = p.lineno_;
  long frames;
  const std::string_view fv = value_after("Frames:");
  if (fv.empty()) p.Fail("expected 'Frames: N'");
  if (!ParseInt(fv, &frames) || frames < 0 || frames > 100000000) p.Fail("bad frame count");
  if (!p.NextLine()) p.Fail("expected 'Frame Time: T'");
  std::string_view tv = value_after("Frame Time:");
  if (tv.empty() && p.words_.size() >= 2 && p.words_[0] == "Frame" && StartsWith(p.words_[1], "Time:"))
    tv = Trim(p.line_.substr(p.line_.find(':') + 1));
  if (tv.empty()) p.Fail("expected 'Frame Time: T'");
  double ft;
  if (!ParseDouble(tv, &ft) || !(ft > 0)) p.Fail("frame time must be a positive number");
  out.skeleton.Finalize();
  const int nch = out.skeleton.num_channels();
  // The motion block starts after the Frame Time line.
  const char* b = p.line_.data() + p.line_.size();
  const char* const e = text.data() + text.size();
  while (b < e && *b != '\n') ++b;
  if (b < e) ++b;
  // Bound the allocation by what the text could hold (at least 2 bytes per value).
  const size_t rest = static_cast<size_t>(e - b);
  if (static_cast<double>(frames) * std::max(nch, 1) * 2 > static_cast<double>(rest) + 2)
    throw Error(AtLine(path, frames_line) + "Frames: " + std::to_string(frames) + " is more than the file holds");
  out.motion.Resize(static_cast<int>(frames), nch);
  out.motion.frame_time = ft;

  // Per-channel factor from file units to the library's (degrees to radians, file
  // length units to metres, axis sign), applied while parsing.
  const AxisMap to_world = FileFromWorld(opt.up).Inverse();
  const AxisMap inv = to_world.Inverse();
  std::vector<double> mul(size_t(std::max(nch, 1)), 1.0);
  for (const Joint& j : out.skeleton.joints)
    for (size_t c = 0; c < j.channels.size(); ++c) {
      const double sign = inv.sign[ChannelAxis(j.channels[c])];
      mul[j.first_channel + c] =
          sign * (IsRotation(j.channels[c]) ? kPi / 180.0 : 1.0 / opt.file_units_per_metre);
    }

  long lineno = p.lineno_ + 1;
  const size_t total = static_cast<size_t>(frames) * nch;
  double* v = out.motion.values.data();
  size_t k = 0;
  int c = 0;
  // Each frame is one line: a line with another count of values is an error at that line
  // (values shifted from one line to the next would otherwise land in the wrong channels).
  long on_line = 0;
  auto end_line = [&] {
    if (on_line != 0 && on_line != nch)
      throw Error(AtLine(path, lineno) + "frame " + std::to_string((k - 1) / std::max(nch, 1)) + " has " +
                  std::to_string(on_line) + " values, the hierarchy has " + std::to_string(nch) + " channels");
    on_line = 0;
  };
  while (b < e) {
    const char ch = *b;
    if (ch == ' ' || ch == '\t' || ch == '\r') {
      ++b;
      continue;
    }
    if (ch == '\n') {
      end_line();
      ++lineno;
      ++b;
      continue;
    }
    if (k >= total) throw Error(AtLine(path, lineno) + "more values than Frames x channels");
    if (ch == '+') ++b;
    double x;
    const char* q = FastDecimal(b, e, &x);
    if (!q) {
      const auto r = std::from_chars(b, e, x);
      if (r.ec != std::errc() || (r.ptr < e && !IsBlank(*r.ptr)) || !std::isfinite(x))
        throw Error(AtLine(path, lineno) + "bad number in frame " + std::to_string(k / std::max(nch, 1)));
      q = r.ptr;
    }
    v[k++] = x * mul[c];
    ++on_line;
    if (++c == nch) c = 0;
    b = q;
  }
  end_line();
  if (!text.empty() && text.back() == '\n') --lineno;  // name the last line, not the one after
  if (k < total)
    throw Error(AtLine(path, lineno) + "file ends after " + std::to_string(k) + " of " +
                std::to_string(total) + " values (" + std::to_string(frames) + " frames x " +
                std::to_string(nch) + " channels)");
  ChangeAxes(to_world, 1.0 / opt.file_units_per_metre, &out.skeleton, nullptr);
  return out;
}

BvhFile ReadBvh(const std::string& path, const BvhOptions& opt) {
  return ParseBvh(ReadFile(path), path, opt);
}

namespace {
void Indent(std::string* s, int d) { s->append(size_t(d), '\t'); }
void AppendNum(std::string* s, double v, int prec) {
  char buf[64];
  if (v == 0) v = 0;  // no "-0"
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::general, prec);
  s->append(buf, r.ptr);
}
std::string CleanName(const std::string& n, size_t i) {
  std::string o;
  for (char ch : n) o += (ch == '\n' || ch == '\r' || ch == '{' || ch == '}') ? ' ' : ch;
  const std::string_view t = Trim(o);
  return t.empty() ? "joint" + std::to_string(i) : std::string(t);
}
}  // namespace

std::string BvhToString(const Skeleton& skel_in, const Motion& motion_in, const BvhWriteOptions& opt) {
  if (!(opt.file_units_per_metre > 0)) throw Error("BVH writer: file units per metre must be positive");
  if (opt.precision < 1 || opt.precision > 17) throw Error("BVH writer: precision must be 1..17");
  if (motion_in.num_channels != skel_in.num_channels() ||
      motion_in.values.size() != size_t(motion_in.num_frames) * motion_in.num_channels)
    throw Error("BVH writer: motion does not match the skeleton's channels");
  if (!(motion_in.frame_time > 0)) throw Error("BVH writer: frame time must be positive");
  Skeleton skel = skel_in;
  Motion motion = motion_in;
  ChangeAxes(FileFromWorld(opt.up), opt.file_units_per_metre, &skel, &motion);
  // After the change of axes, so that the order names the file's channel letters.
  if (opt.order) ReorderRotations(*opt.order, &skel, &motion);

  // Depth-first order from the roots, whatever order the joints are stored in.
  const int n = skel.num_joints();
  std::vector<std::vector<int>> kids(size_t(n) + 1);
  for (int i = 0; i < n; ++i) {
    const int par = skel.joints[i].parent;
    if (par >= n || par == i) throw Error("BVH writer: joint '" + skel.joints[i].name + "' has a bad parent");
    kids[par < 0 ? n : par].push_back(i);
  }
  std::string s = "HIERARCHY\n";
  std::vector<int> order;  // joints in the order their channels are written
  std::vector<char> seen(size_t(n), 0);
  struct Item {
    int joint;
    size_t next_child;
  };
  std::vector<Item> stack;
  for (int root : kids[n]) {
    stack.push_back({root, 0});
    while (!stack.empty()) {
      Item& it = stack.back();
      const Joint& j = skel.joints[it.joint];
      const int d = static_cast<int>(stack.size()) - 1;
      if (it.next_child == 0) {
        if (seen[it.joint]++) throw Error("BVH writer: cycle in the joint hierarchy");
        const bool end_site = j.end_site && j.channels.empty() && kids[it.joint].empty() && j.parent >= 0;
        Indent(&s, d);
        if (end_site) s += "End Site\n";
        else s += (j.parent < 0 ? "ROOT " : "JOINT ") + CleanName(j.name, it.joint) + "\n";
        Indent(&s, d);
        s += "{\n";
        Indent(&s, d + 1);
        s += "OFFSET";
        for (int k = 0; k < 3; ++k) {
          s += ' ';
          AppendNum(&s, j.offset[k], 10);
        }
        s += "\n";
        if (!end_site) {
          Indent(&s, d + 1);
          s += "CHANNELS " + std::to_string(j.channels.size());
          for (Channel c : j.channels) s += " " + ChannelName(c);
          s += "\n";
          order.push_back(it.joint);
          if (kids[it.joint].empty()) {
            // A joint needs an end: BVH readers expect every leaf to be an End Site.
            Indent(&s, d + 1);
            s += "End Site\n";
            Indent(&s, d + 1);
            s += "{\n";
            Indent(&s, d + 2);
            s += "OFFSET 0 0 0\n";
            Indent(&s, d + 1);
            s += "}\n";
          }
        }
      }
      if (it.next_child < kids[it.joint].size()) {
        const int c = kids[it.joint][it.next_child++];
        stack.push_back({c, 0});
        continue;
      }
      Indent(&s, d);
      s += "}\n";
      stack.pop_back();
    }
  }
  if (std::count(seen.begin(), seen.end(), 0) > 0) throw Error("BVH writer: joints unreachable from a root");
  s += "MOTION\nFrames: " + std::to_string(motion.num_frames) + "\nFrame Time: ";
  {
    // Shortest text that reads back to the same double: rates survive round trips.
    char ft[64];
    s.append(ft, std::to_chars(ft, ft + sizeof(ft), motion.frame_time).ptr);
  }
  s += "\n";
  // Source channel index and unit factor for each written column.
  std::vector<int> col;
  std::vector<double> mul;
  for (int ji : order) {
    const Joint& j = skel.joints[ji];
    for (size_t c = 0; c < j.channels.size(); ++c) {
      col.push_back(j.first_channel + static_cast<int>(c));
      mul.push_back(IsRotation(j.channels[c]) ? 180.0 / kPi : 1.0);
    }
  }
  s.reserve(s.size() + size_t(motion.num_frames) * col.size() * (opt.precision + 4));
  char buf[64];
  for (int f = 0; f < motion.num_frames; ++f) {
    const double* v = motion.frame(f);
    for (size_t c = 0; c < col.size(); ++c) {
      double x = v[col[c]] * mul[c];
      if (x == 0) x = 0;
      char* q = buf;
      if (c) *q++ = ' ';
      q = std::to_chars(q, buf + sizeof(buf), x, std::chars_format::general, opt.precision).ptr;
      s.append(buf, q);
    }
    s += '\n';
  }
  return s;
}

void WriteBvh(const std::string& path, const Skeleton& skel, const Motion& motion,
              const BvhWriteOptions& opt) {
  WriteFileAtomic(path, BvhToString(skel, motion, opt));
}

}  // namespace mocap
