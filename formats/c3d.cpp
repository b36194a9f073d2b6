// C3D reader and writer. Every read is bounds-checked against the buffer and every
// count is bounded by what the file can hold, so a hostile file gives an Error naming
// the byte offset, never a crash or a giant allocation.
#include "formats/c3d.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/error.h"
#include "core/warn.h"
#include "core/fileio.h"
#include "formats/text.h"

namespace mocap {

namespace {

enum class Proc { kIntel = 1, kDec = 2, kMips = 3 };

struct Param {
  int group_id = 0;
  std::string name;
  int type = 0;               // -1 char, 1 byte, 2 int16, 4 float
  std::vector<int> dims;
  size_t data = 0;            // byte offset of the values
  std::string description;
  size_t count() const {
    size_t n = 1;
    for (int d : dims) n *= size_t(d);
    return n;
  }
};

std::string Upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// Whether the writer makes GROUP:NAME itself (so a carried copy would clash or go stale).
bool IsWritten(const std::string& group, const std::string& name) {
  const auto series = [&](const char* base) {
    const size_t n = std::strlen(base);
    return name.compare(0, n, base) == 0 &&
           std::all_of(name.begin() + long(n), name.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
  };
  if (group == "MANUFACTURER") return true;
  if (group == "POINT")
    return name == "USED" || name == "FRAMES" || name == "DATA_START" || name == "SCALE" || name == "RATE" ||
           name == "UNITS" || name == "LONG_FRAMES" ||
           series("LABELS") || series("DESCRIPTIONS");
  if (group == "ANALOG")
    return name == "USED" || name == "RATE" || name == "GEN_SCALE" || name == "FORMAT" || name == "BITS" ||
           series("LABELS") || series("DESCRIPTIONS") || series("UNITS") || series("SCALE") || series("OFFSET");
  if (group == "TRIAL") return name == "ACTUAL_START_FIELD" || name == "ACTUAL_END_FIELD";
  return false;
}

// A record's description: a length byte and that many characters, when they fit.
std::string Description(std::string_view b, size_t at, size_t limit) {
  if (at >= limit || at >= b.size()) return "";
  const size_t n = static_cast<uint8_t>(b[at]);
  if (at + 1 + n > limit || at + 1 + n > b.size()) return "";
  return std::string(Trim(b.substr(at + 1, n)));
}

class Reader {
 public:
  Reader(std::string_view b, const std::string& path) : b_(b), path_(path) {}

  [[noreturn]] void Fail(size_t at, const std::string& msg) const {
    throw Error(AtByte(path_, static_cast<long long>(at)) + msg);
  }
  void Need(size_t at, size_t n, const char* what) const {
    if (at > b_.size() || n > b_.size() - at) Fail(at, std::string("file ends inside ") + what);
  }
  uint8_t U8(size_t at) const {
    Need(at, 1, "a byte field");
    return static_cast<uint8_t>(b_[at]);
  }
  int8_t I8(size_t at) const { return static_cast<int8_t>(U8(at)); }
  uint16_t U16(size_t at) const {
    Need(at, 2, "a 16-bit field");
    const uint8_t a = static_cast<uint8_t>(b_[at]), c = static_cast<uint8_t>(b_[at + 1]);
    return proc_ == Proc::kMips ? uint16_t(a << 8 | c) : uint16_t(c << 8 | a);
  }
  int16_t I16(size_t at) const { return static_cast<int16_t>(U16(at)); }
  float F32(size_t at) const {
    Need(at, 4, "a float field");
    const uint8_t* p = reinterpret_cast<const uint8_t*>(b_.data() + at);
    return Float(p);
  }
  // Unchecked decoders for the hot loop (the caller has checked the range).
  float Float(const uint8_t* p) const {
    uint32_t u;
    switch (proc_) {
      case Proc::kMips: u = uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; break;
      case Proc::kDec: {
        // VAX F-float: 16-bit little-endian words, high word first, exponent bias 128
        // with the hidden bit as 0.1f: the IEEE reading of the same bits is 4x too big.
        u = uint32_t(p[1]) << 24 | uint32_t(p[0]) << 16 | uint32_t(p[3]) << 8 | p[2];
        if ((u & 0x7f800000u) == 0) return 0.0f;
        return std::bit_cast<float>(u) * 0.25f;
      }
      default: std::memcpy(&u, p, 4); break;
    }
    return std::bit_cast<float>(u);
  }
  int16_t Int16(const uint8_t* p) const {
    return static_cast<int16_t>(proc_ == Proc::kMips ? (p[0] << 8 | p[1]) : (p[1] << 8 | p[0]));
  }

  std::string_view b_;
  const std::string& path_;
  Proc proc_ = Proc::kIntel;
};

class Params {
 public:
  explicit Params(const Reader& r) : r_(r) {}
  std::vector<Param> list;
  std::map<int, std::string> groups;
  std::map<int, std::string> group_desc;

  // The parameters the writer does not write itself, re-encoded in Intel order.
  std::vector<C3dGroup> Others() const {
    std::vector<C3dGroup> out;
    std::map<int, size_t> at;  // group id -> index in out
    for (const Param& p : list) {
      const auto g = groups.find(p.group_id);
      if (g == groups.end() || IsWritten(g->second, p.name)) continue;
      if (!at.count(p.group_id)) {
        at[p.group_id] = out.size();
        C3dGroup G;
        G.name = g->second;
        const auto d = group_desc.find(p.group_id);
        if (d != group_desc.end()) G.description = d->second;
        out.push_back(std::move(G));
      }
      C3dParameter q;
      q.name = p.name;
      q.description = p.description;
      q.type = p.type;
      q.dims = p.dims;
      const size_t n = p.count();
      if (p.type == -1 || p.type == 1) {
        q.data = std::string(r_.b_.substr(p.data, n));
      } else if (p.type == 2) {
        for (size_t i = 0; i < n; ++i) {
          const uint16_t u = r_.U16(p.data + 2 * i);
          q.data += char(u & 0xff);
          q.data += char(u >> 8);
        }
      } else {
        q.data.resize(4 * n);
        for (size_t i = 0; i < n; ++i) {
          const float f = r_.F32(p.data + 4 * i);
          std::memcpy(q.data.data() + 4 * i, &f, 4);
        }
      }
      out[at[p.group_id]].parameters.push_back(std::move(q));
    }
    return out;
  }

  const Param* Find(const std::string& group, const std::string& name) const {
    for (const Param& p : list) {
      auto g = groups.find(p.group_id);
      if (g != groups.end() && g->second == group && p.name == name) return &p;
    }
    return nullptr;
  }
  double Number(const Param& p, size_t i) const {
    switch (p.type) {
      case 1: return r_.U8(p.data + i);
      case 2: return r_.I16(p.data + 2 * i);
      case 4: return r_.F32(p.data + 4 * i);
      default: return 0.0;
    }
  }
  std::vector<double> Numbers(const std::string& g, const std::string& n) const {
    const Param* p = Find(g, n);
    std::vector<double> v;
    if (!p || p->type == -1) return v;
    const size_t c = p->count();
    for (size_t i = 0; i < c; ++i) v.push_back(Number(*p, i));
    return v;
  }
  // An int16 count read as unsigned (files store up to 65535 in it).
  long Count(const std::string& g, const std::string& n, long def) const {
    const Param* p = Find(g, n);
    if (!p || p->type == -1 || p->count() == 0) return def;
    if (p->type == 2) return r_.U16(p->data);
    return static_cast<long>(Number(*p, 0));
  }
  bool Has(const std::string& g, const std::string& n) const { return Find(g, n) != nullptr; }
  double Real(const std::string& g, const std::string& n, double def) const {
    const Param* p = Find(g, n);
    if (!p || p->type == -1 || p->count() == 0) return def;
    return Number(*p, 0);
  }
  std::vector<std::string> Strings(const std::string& g, const std::string& n) const {
    std::vector<std::string> out;
    const Param* p = Find(g, n);
    if (!p || p->type != -1) return out;
    if (p->dims.empty()) return out;
    const size_t len = p->dims[0];
    if (len == 0) return out;
    const size_t n_str = p->count() / len;  // count() is bounded by the file size
    for (size_t i = 0; i < n_str; ++i) {
      std::string s(r_.b_.substr(p->data + i * len, len));
      // Trailing blanks pad C3D strings; NULs appear in some writers' output.
      s.erase(std::find(s.begin(), s.end(), '\0'), s.end());
      out.emplace_back(Trim(s));
    }
    return out;
  }
  // LABELS, LABELS2, LABELS3, ... concatenated.
  std::vector<std::string> Series(const std::string& g, const std::string& n) const {
    std::vector<std::string> out = Strings(g, n);
    for (int k = 2; k < 100 && Has(g, n + std::to_string(k)); ++k) {
      auto more = Strings(g, n + std::to_string(k));
      out.insert(out.end(), more.begin(), more.end());
    }
    return out;
  }
  std::string Text(const Param& p) const {
    std::string s;
    if (p.type == -1) {
      auto g = groups.find(p.group_id);
      const auto v = Strings(g == groups.end() ? "" : g->second, p.name);
      for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
      return s;
    }
    const size_t c = std::min<size_t>(p.count(), 64);
    char buf[64];
    for (size_t i = 0; i < c; ++i) {
      std::snprintf(buf, sizeof(buf), "%s%.7g", i ? ", " : "", Number(p, i));
      s += buf;
    }
    if (p.count() > c) s += ", ...";
    return s;
  }

 private:
  const Reader& r_;
};

double UnitsToMetres(const std::string& u) {
  const std::string s = Upper(u);
  if (s == "MM" || s.empty()) return 1e-3;
  if (s == "CM") return 1e-2;
  if (s == "M") return 1.0;
  if (s == "IN" || s == "INCH" || s == "INCHES") return 0.0254;
  return 0.0;
}

}  // namespace

C3dFile ParseC3d(std::string_view bytes, const std::string& path) {
  Reader r(bytes, path);
  C3dFile out;
  if (bytes.size() < 512) r.Fail(bytes.size(), "file is shorter than the 512-byte C3D header");
  const uint8_t param_block = r.U8(0);
  if (param_block == 0) r.Fail(0, "parameter section pointer is 0");
  const size_t pstart = size_t(param_block - 1) * 512;
  if (pstart + 4 > bytes.size())
    r.Fail(0, "parameter section pointer (block " + std::to_string(param_block) +
                  ") points past the end of the file");
  if (r.U8(1) != 0x50) out.warnings.push_back("header key byte is not 0x50");
  const int proc = int(r.U8(pstart + 3)) - 83;
  if (proc < 1 || proc > 3)
    r.Fail(pstart + 3, "unknown processor type " + std::to_string(r.U8(pstart + 3)) +
                           " (84 Intel, 85 DEC, 86 MIPS)");
  r.proc_ = static_cast<Proc>(proc);
  out.processor = proc == 1 ? "Intel" : proc == 2 ? "DEC" : "MIPS";

  // Header (word numbers of the C3D manual, 1-based, minus one times two).
  const long h_points = r.U16(2);
  const long h_analog_words = r.U16(4);
  const long h_first = r.U16(6);
  const long h_last = r.U16(8);
  const double h_scale = r.F32(12);
  const long h_data_start = r.U16(16);
  const long h_analog_per_frame = r.U16(18);
  const double h_rate = r.F32(20);

  // Parameter section: a chain of group and parameter records.
  Params P(r);
  // The chain stays inside the blocks the section declares (some writers leave the
  // last record's "next" pointing past them).
  const size_t nblocks = r.U8(pstart + 2);
  const size_t plimit = nblocks > 0 ? std::min(bytes.size(), pstart + nblocks * 512) : bytes.size();
  size_t p = pstart + 4;
  size_t chain_end = p;  // the end of the last record read
  while (p + 2 <= plimit) {
    const int nchars = std::abs(int(r.I8(p)));
    const int id = r.I8(p + 1);
    if (nchars == 0 || id == 0) break;
    const size_t name_at = p + 2;
    r.Need(name_at, size_t(nchars) + 2, "a parameter name");
    std::string name = Upper(std::string(bytes.substr(name_at, nchars)));
    const size_t q = name_at + nchars;
    const long off = r.I16(q);
    chain_end = std::max(chain_end, q + 2);
    if (id < 0) {
      P.groups[-id] = name;
      if (q + 2 < plimit) P.group_desc[-id] = Description(bytes, q + 2, plimit);
    } else {
      Param prm;
      prm.group_id = id;
      prm.name = name;
      prm.type = r.I8(q + 2);
      if (prm.type != -1 && prm.type != 1 && prm.type != 2 && prm.type != 4)
        r.Fail(q + 2, "parameter " + name + " has unknown type " + std::to_string(prm.type));
      const int nd = r.U8(q + 3);
      size_t count = 1;
      for (int d = 0; d < nd; ++d) {
        prm.dims.push_back(r.U8(q + 4 + d));
        count *= size_t(prm.dims.back());
        // Bounded at every step: a product of up to 255 dimensions must not wrap.
        if (count > bytes.size()) r.Fail(q + 3, "parameter " + name + " is larger than the file");
      }
      prm.data = q + 4 + nd;
      r.Need(prm.data, prm.count() * size_t(std::abs(prm.type)), "a parameter's values");
      prm.description = Description(bytes, prm.data + prm.count() * size_t(std::abs(prm.type)), plimit);
      chain_end = std::max(chain_end, prm.data + prm.count() * size_t(std::abs(prm.type)));
      P.list.push_back(std::move(prm));
    }
    if (off == 0) break;  // 0 marks the last record
    if (off < 0)
      r.Fail(q, "parameter " + name + ": the pointer to the next record points backwards (" + std::to_string(off) + ")");
    p = q + size_t(off);
  }
  for (const Param& prm : P.list) {
    auto g = P.groups.find(prm.group_id);
    out.parameters[(g == P.groups.end() ? "?" : g->second) + ":" + prm.name] = P.Text(prm);
  }
  out.other_parameters = P.Others();

  // Point section layout; parameters win over the header where both exist.
  const Param* scale_param = P.Find("POINT", "SCALE");
  const size_t scale_at = scale_param && scale_param->type != -1 ? scale_param->data : 12;
  double scale = P.Real("POINT", "SCALE", h_scale);
  if (!std::isfinite(scale)) r.Fail(scale_at, "POINT:SCALE is not a finite number");
  if (scale == 0) {
    // Integer data would all read as 0; float data needs the scale only for residuals.
    if (!(h_scale < 0)) r.Fail(scale_at, "POINT:SCALE is 0, so integer point data cannot be scaled");
    out.warnings.push_back("POINT:SCALE is 0; the header's scale " + std::to_string(h_scale) + " (float data) is used");
    scale = h_scale;
  }
  if (P.Has("POINT", "SCALE") && (scale < 0) != (h_scale < 0))
    out.warnings.push_back("header and POINT:SCALE disagree on integer/float data");
  out.point_scale = scale;
  out.float_data = scale < 0;
  const double abs_scale = std::abs(scale);
  long npoints = P.Count("POINT", "USED", h_points);
  double rate = P.Real("POINT", "RATE", h_rate);
  if (!(rate > 0 && std::isfinite(rate))) rate = h_rate;
  if (!(rate > 0 && std::isfinite(rate) && rate < 1e7)) r.Fail(20, "frame rate is not a positive number");
  out.markers.fps = rate;
  out.point_units = "mm";
  {
    auto u = P.Strings("POINT", "UNITS");
    if (!u.empty() && !u[0].empty()) out.point_units = u[0];
  }
  double to_metres = UnitsToMetres(out.point_units);
  if (to_metres == 0) {
    out.warnings.push_back("unknown POINT:UNITS '" + out.point_units + "', taken as mm");
    to_metres = 1e-3;
  }

  // Analog section layout.
  long nanalog = P.Count("ANALOG", "USED", -1);
  long spf = h_analog_per_frame;
  long analog_words = h_analog_words;
  if (nanalog < 0) nanalog = (spf > 0) ? analog_words / spf : 0;
  if (nanalog > 0 && analog_words % nanalog == 0) spf = analog_words / nanalog;
  if (nanalog == 0) spf = 0;
  if (nanalog > 0 && spf <= 0) {
    const double arate = P.Real("ANALOG", "RATE", 0);
    spf = std::lround(arate / rate);
  }
  if (nanalog > 0 && spf * nanalog != analog_words) {
    out.warnings.push_back("header analog word count disagrees with ANALOG:USED");
    analog_words = spf * nanalog;
  }
  if (spf < 0 || spf > 100000 || analog_words > 10000000) r.Fail(4, "absurd analog sample counts");

  // Data block and frame count.
  // The data follow the parameter records: a start among them (or before them) would
  // read parameter bytes as samples. POINT:DATA_START stands in for a header word that is 0
  // or points there; a disagreement of two usable ones is noted, the header's taken.
  const long first_free_block = long((chain_end + 511) / 512) + 1;
  const long p_data_start = P.Has("POINT", "DATA_START") ? P.Count("POINT", "DATA_START", 0) : 0;
  const auto usable = [&](long b) { return b >= first_free_block; };
  long data_block = h_data_start;
  if (!usable(data_block)) {
    if (usable(p_data_start)) {
      if (data_block != 0)
        out.warnings.push_back("header data start block " + std::to_string(data_block) +
                               " lies among the parameters; POINT:DATA_START " +
                               std::to_string(p_data_start) + " is used");
      data_block = p_data_start;
    } else if (data_block == 0) {
      r.Fail(16, "no data start block");
    } else {
      r.Fail(16, "data start block " + std::to_string(data_block) + " lies among the parameters (blocks " +
                     std::to_string(pstart / 512 + 1) + " to " + std::to_string(first_free_block - 1) + ")");
    }
  } else if (p_data_start != 0 && p_data_start != data_block) {
    out.warnings.push_back("header data start block " + std::to_string(data_block) + " and POINT:DATA_START " +
                           std::to_string(p_data_start) + " disagree; the header's is used");
  }
  const size_t data_at = size_t(data_block - 1) * 512;
  if (data_at > bytes.size()) r.Fail(16, "data start block " + std::to_string(data_block) + " lies past the end of the file");
  const size_t word = out.float_data ? 4 : 2;
  long claimed = h_last >= h_first ? h_last - h_first + 1 : 0;
  if (npoints != h_points) {
    // The header and POINT:USED disagree: take the count whose frames fit in the file
    // (POINT:USED when both or neither do).
    auto fits = [&](long n) {
      const size_t fb = (size_t(n) * 4 + size_t(analog_words)) * word;
      return fb == 0 || (bytes.size() - data_at) / fb >= size_t(std::max(claimed, 1L));
    };
    const bool used_fits = fits(npoints), header_fits = fits(h_points);
    out.warnings.push_back("header says " + std::to_string(h_points) + " points, POINT:USED " +
                           std::to_string(npoints) + (header_fits && !used_fits ? "; the header's count is used" : ""));
    if (header_fits && !used_fits) npoints = h_points;
  }
  const size_t frame_bytes = (size_t(npoints) * 4 + size_t(analog_words)) * word;
  if (P.Has("POINT", "FRAMES")) claimed = P.Count("POINT", "FRAMES", claimed);
  if (P.Has("TRIAL", "ACTUAL_START_FIELD") && P.Has("TRIAL", "ACTUAL_END_FIELD")) {
    const auto s = P.Numbers("TRIAL", "ACTUAL_START_FIELD"), e = P.Numbers("TRIAL", "ACTUAL_END_FIELD");
    if (s.size() >= 2 && e.size() >= 2) {
      auto w32 = [](double lo, double hi) {
        return long(uint16_t(int16_t(lo))) | (long(uint16_t(int16_t(hi))) << 16);
      };
      const long n = w32(e[0], e[1]) - w32(s[0], s[1]) + 1;
      if (n > 65535 && claimed >= 65535) claimed = n;
    }
  }
  if (P.Has("POINT", "LONG_FRAMES")) {
    const double lf = P.Real("POINT", "LONG_FRAMES", 0);
    if (lf > 0 && lf < 1e9) claimed = std::lround(lf);
  }
  out.header_frames = claimed;
  out.first_frame = static_cast<int>(h_first);
  // The header's 16-bit first frame saturates at 65535 (or keeps the low 16 bits, by
  // some writers): TRIAL:ACTUAL_START_FIELD holds the whole number (two 16-bit words,
  // low first). Where the two disagree otherwise, the parameter wins, with a note.
  if (P.Has("TRIAL", "ACTUAL_START_FIELD")) {
    const auto s = P.Numbers("TRIAL", "ACTUAL_START_FIELD");
    if (s.size() >= 2) {
      const long first = long(uint16_t(int16_t(s[0]))) | (long(uint16_t(int16_t(s[1]))) << 16);
      if (first != h_first && first >= 1 && first < 2000000000) {  // 0: not set
        const bool saturated = h_first == 65535 && first >= 65535;
        const bool wrapped = first > 65535 && (first & 0xffff) == h_first;
        if (!saturated && !wrapped)
          out.warnings.push_back("header first frame " + std::to_string(h_first) + " and TRIAL:ACTUAL_START_FIELD " +
                                 std::to_string(first) + " disagree; TRIAL's is used");
        out.first_frame = static_cast<int>(first);
      }
    }
  }
  long frames = claimed;
  if (frame_bytes > 0) {
    const size_t stored_whole = (bytes.size() - data_at) / frame_bytes;
    // Frames of zero bytes within the last 512-byte block are its padding (writers
    // fill the block out), not samples at the origin.
    size_t stored = stored_whole;
    while (stored > 0) {
      const size_t at = data_at + (stored - 1) * frame_bytes;
      if (bytes.size() - at > 511) break;
      if (bytes.substr(at, frame_bytes).find_first_not_of('\0') != std::string_view::npos) break;
      --stored;
    }
    // POINT:FRAMES disagreeing with a header count that the file holds: the header's.
    const long h_claimed = h_last >= h_first ? h_last - h_first + 1 : 0;
    if (claimed != h_claimed && size_t(claimed) > stored && h_claimed > 0 && size_t(h_claimed) <= stored_whole &&
        claimed < 65535) {
      out.warnings.push_back("POINT:FRAMES says " + std::to_string(claimed) + " frames, the header " +
                             std::to_string(h_claimed) + ", which the file holds; the header's count is used");
      claimed = h_claimed;
      out.header_frames = claimed;
      frames = claimed;
    }
    if (claimed >= 65535 && stored > size_t(claimed)) {
      // The 16-bit frame count saturated: take what the file holds, less the padding.
      frames = static_cast<long>(stored);
    } else if (size_t(claimed) > stored_whole || (size_t(claimed) > stored && stored < stored_whole)) {
      out.warnings.push_back("header claims " + std::to_string(claimed) + " frames, file holds " +
                             std::to_string(stored) +
                             (stored < stored_whole ? " (and the zero padding of its last block)" : ""));
      frames = static_cast<long>(stored);
    }
  } else {
    frames = std::min<long>(claimed, 1000000);  // nothing stored per frame
  }

  // Labels and descriptions.
  std::vector<std::string> labels = P.Series("POINT", "LABELS");
  if (long(labels.size()) > npoints) labels.resize(npoints);
  for (long i = long(labels.size()); i < npoints; ++i) labels.push_back("*" + std::to_string(i + 1));
  for (long i = 0; i < npoints; ++i)
    if (labels[i].empty()) labels[i] = "*" + std::to_string(i + 1);
  out.descriptions = P.Series("POINT", "DESCRIPTIONS");
  out.descriptions.resize(npoints);

  if (const std::string r = RepeatedLabels(labels); !r.empty())
    out.warnings.push_back("labels given to more than one point (the first is the one found by name): " + r);
  out.markers.Resize(static_cast<int>(frames), labels);
  C3dAnalog& A = out.analog;
  A.samples_per_frame = static_cast<int>(spf);
  A.rate = P.Real("ANALOG", "RATE", rate * spf);
  A.labels = P.Series("ANALOG", "LABELS");
  A.labels.resize(nanalog);
  for (long c = 0; c < nanalog; ++c)
    if (A.labels[c].empty()) A.labels[c] = "A" + std::to_string(c + 1);
  A.descriptions = P.Series("ANALOG", "DESCRIPTIONS");
  A.descriptions.resize(nanalog);
  A.units = P.Series("ANALOG", "UNITS");
  A.units.resize(nanalog);
  std::vector<double> ascale = P.Numbers("ANALOG", "SCALE");
  std::vector<double> aoff = P.Numbers("ANALOG", "OFFSET");
  const double gen = P.Real("ANALOG", "GEN_SCALE", 1.0);
  const bool unsigned_analog = [&] {
    auto f = P.Strings("ANALOG", "FORMAT");
    return !f.empty() && Upper(f[0]) == "UNSIGNED";
  }();
  // Non-finite scales would write NaN analog values: an error at the parameter.
  const auto require_finite = [&](const char* name, const std::vector<double>& v) {
    for (size_t i = 0; i < v.size() && i < size_t(std::max(0L, nanalog)); ++i)
      if (!std::isfinite(v[i])) {
        const Param* q = P.Find("ANALOG", name);
        r.Fail(q ? q->data : 0, std::string("ANALOG:") + name + " of channel " + std::to_string(i + 1) +
                                    " is not a finite number");
      }
  };
  require_finite("SCALE", ascale);
  require_finite("OFFSET", aoff);
  if (nanalog > 0 && !std::isfinite(gen)) {
    const Param* q = P.Find("ANALOG", "GEN_SCALE");
    r.Fail(q ? q->data : 0, "ANALOG:GEN_SCALE is not a finite number");
  }
  ascale.resize(nanalog, 1.0);
  aoff.resize(nanalog, 0.0);
  if (unsigned_analog)
    for (double& o : aoff) o = static_cast<double>(uint16_t(int16_t(o)));
  A.values.assign(size_t(frames) * spf * nanalog, 0.0);

  const uint8_t* base = reinterpret_cast<const uint8_t*>(bytes.data() + data_at);
  for (long f = 0; frame_bytes > 0 && f < frames; ++f) {
    const uint8_t* fp = base + size_t(f) * frame_bytes;
    for (long m = 0; m < npoints; ++m) {
      const uint8_t* s = fp + size_t(m) * 4 * word;
      double x, y, z;
      long w;
      bool valid;
      if (out.float_data) {
        x = r.Float(s), y = r.Float(s + 4), z = r.Float(s + 8);
        const float wf = r.Float(s + 12);
        valid = std::isfinite(wf) && wf >= 0;
        w = valid ? std::min<long>(static_cast<long>(wf), 65535) : -1;
      } else {
        x = r.Int16(s) * abs_scale, y = r.Int16(s + 2) * abs_scale, z = r.Int16(s + 4) * abs_scale;
        w = r.Int16(s + 6);
        valid = w >= 0;
      }
      valid = valid && std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
      if (!valid) continue;
      const size_t k = out.markers.index(static_cast<int>(f), static_cast<int>(m));
      out.markers.points[k] = Eigen::Vector3d(x, y, z) * to_metres;
      out.markers.residual[k] = static_cast<float>((w & 0xff) * abs_scale);
      out.markers.cameras[k] = static_cast<uint32_t>((w >> 8) & 0x7f);
    }
    const uint8_t* ap = fp + size_t(npoints) * 4 * word;
    double* av = A.values.data() + size_t(f) * spf * nanalog;
    for (long i = 0; i < spf * nanalog; ++i) {
      const long c = i % nanalog;
      double raw;
      if (out.float_data) raw = r.Float(ap + 4 * i);
      else if (unsigned_analog) raw = static_cast<uint16_t>(r.Int16(ap + 2 * i));
      else raw = r.Int16(ap + 2 * i);
      av[i] = (raw - aoff[c]) * ascale[c] * gen;
    }
  }
  return out;
}

C3dFile ReadC3dFile(const std::string& path) {
  C3dFile f = ParseC3d(ReadFile(path), path);
  for (const std::string& w : f.warnings) Warn(path + ": " + w);
  return f;
}
MarkerTrajectories ReadC3d(const std::string& path) { return ReadC3dFile(path).markers; }

// ---------------------------------------------------------------------------------
// Writer: Intel byte order, float data, one parameter record after another.

namespace {

class ParamWriter {
 public:
  void Group(int id, const std::string& name, const std::string& desc) {
    Begin(-id, name);
    Put16(int16_t(3 + desc.size()));
    PutDesc(desc);
  }
  void Int16s(int gid, const std::string& name, const std::vector<int>& v, bool scalar = false) {
    std::string data;
    for (int x : v) {
      const uint16_t u = static_cast<uint16_t>(x);
      data += char(u & 0xff);
      data += char(u >> 8);
    }
    Record(gid, name, 2, scalar ? std::vector<int>{} : std::vector<int>{int(v.size())}, data);
  }
  void Floats(int gid, const std::string& name, const std::vector<float>& v, bool scalar = false) {
    std::string data(v.size() * 4, '\0');
    if (!v.empty()) std::memcpy(data.data(), v.data(), data.size());
    Record(gid, name, 4, scalar ? std::vector<int>{} : std::vector<int>{int(v.size())}, data);
  }
  void Strings(int gid, const std::string& name, const std::vector<std::string>& v) {
    size_t len = 1;
    for (const auto& s : v) len = std::max(len, s.size());
    len = std::min<size_t>(len, 255);
    std::string data;
    for (const auto& s : v) {
      std::string t = s.substr(0, len);
      t.resize(len, ' ');
      data += t;
    }
    Record(gid, name, -1, {int(len), int(v.size())}, data);
  }
  void String(int gid, const std::string& name, const std::string& s) {
    std::string t = s.substr(0, 255);
    Record(gid, name, -1, {int(std::max<size_t>(t.size(), 1))}, t.empty() ? " " : t);
  }
  // Strings in chunks of 255 (a dimension is one byte): NAME, NAME2, NAME3, ...
  void StringSeries(int gid, const std::string& name, const std::vector<std::string>& v) {
    size_t i = 0;
    int k = 1;
    do {
      const size_t n = std::min<size_t>(255, v.size() - i);
      Strings(gid, k == 1 ? name : name + std::to_string(k), {v.begin() + i, v.begin() + i + n});
      i += n;
      ++k;
    } while (i < v.size());
  }
  // A parameter carried from another file as it was; one that a record cannot hold
  // (32767 bytes at most) is left out.
  void Carried(int gid, const C3dParameter& p) {
    if (p.name.empty() || p.name.size() > 127 || p.dims.size() > 7 ||
        p.data.size() + p.dims.size() + p.description.size() + 8 > 32767)
      return;
    Record(gid, p.name, p.type, p.dims, p.data, p.description);
  }
  std::string Finish() {
    // The last record's "next" offset is 0: the end of the chain.
    if (last_off_ != std::string::npos) out_[last_off_] = out_[last_off_ + 1] = 0;
    return out_;
  }

 private:
  void Begin(int id, const std::string& name) {
    out_ += char(name.size());
    out_ += char(static_cast<int8_t>(id));
    out_ += name;
    last_off_ = out_.size();
  }
  void Put16(int16_t v) {
    out_ += char(v & 0xff);
    out_ += char((uint16_t(v) >> 8) & 0xff);
  }
  void PutDesc(const std::string& d) {
    const std::string t = d.substr(0, 255);
    out_ += char(t.size());
    out_ += t;
  }
  void Record(int gid, const std::string& name, int type, const std::vector<int>& dims,
              const std::string& data, const std::string& description = "") {
    const std::string desc = description.substr(0, 255);
    const size_t next = 2 + 1 + 1 + dims.size() + data.size() + 1 + desc.size();
    if (next > 32767) throw Error("C3D writer: parameter " + name + " is too large");
    Begin(gid, name);
    Put16(int16_t(next));
    out_ += char(static_cast<int8_t>(type));
    out_ += char(dims.size());
    for (int d : dims) out_ += char(static_cast<uint8_t>(d));
    out_ += data;
    PutDesc(desc);
  }
  std::string out_;
  size_t last_off_ = std::string::npos;
};

void Put16At(std::string* s, size_t at, uint16_t v) {
  (*s)[at] = char(v & 0xff);
  (*s)[at + 1] = char(v >> 8);
}
void PutF32At(std::string* s, size_t at, float v) { std::memcpy(s->data() + at, &v, 4); }

}  // namespace

std::string C3dToBytes(const MarkerTrajectories& m, const C3dWriteOptions& opt) {
  const int nm = m.num_markers();
  const long nf = m.num_frames;
  if (nm > 65535) throw Error("C3D writer: more than 65535 markers");
  if (!(m.fps > 0) || !std::isfinite(m.fps)) throw Error("C3D writer: frame rate must be positive");
  if (opt.units != "mm" && opt.units != "m") throw Error("C3D writer: units must be mm or m");
  const double from_m = opt.units == "m" ? 1.0 : 1000.0;
  const C3dAnalog* A = opt.analog;
  const int na = A ? A->num_channels() : 0;
  const int spf = A && na > 0 ? A->samples_per_frame : 0;
  if (A && na > 0 && A->values.size() != size_t(nf) * spf * na)
    throw Error("C3D writer: analog data size does not match frames x samples x channels");
  if (long(na) * spf > 65535) throw Error("C3D writer: too many analog samples per frame");

  double rs = opt.residual_scale;
  if (rs <= 0) {
    float maxr = 0;
    for (float r : m.residual) maxr = std::max(maxr, r);
    rs = std::max(0.01, double(maxr) / 255.0);
  }

  const long first = std::max(1, opt.first_frame);
  const long last = first + nf - 1;
  ParamWriter W;
  W.Group(1, "POINT", "3-D point parameters");
  W.Int16s(1, "USED", {nm}, true);
  W.Int16s(1, "FRAMES", {int(std::min<long>(nf, 65535))}, true);
  W.Int16s(1, "DATA_START", {0}, true);  // patched below
  W.Floats(1, "SCALE", {float(-rs)}, true);
  W.Floats(1, "RATE", {float(m.fps)}, true);
  W.String(1, "UNITS", opt.units);
  W.StringSeries(1, "LABELS", m.labels);
  std::vector<std::string> desc = opt.descriptions;
  desc.resize(nm);
  W.StringSeries(1, "DESCRIPTIONS", desc);
  if (nf > 65535) W.Floats(1, "LONG_FRAMES", {float(nf)}, true);
  // Parameters carried into one of the writer's own groups follow its own ones.
  const auto carried = [&](const std::string& group, int gid) {
    if (opt.other_parameters)
      for (const C3dGroup& g : *opt.other_parameters)
        if (g.name == group)
          for (const C3dParameter& p : g.parameters) W.Carried(gid, p);
  };
  // The screen axes of the file the points came from, else Z up.
  bool screen_carried = false;
  if (opt.other_parameters)
    for (const C3dGroup& g : *opt.other_parameters)
      if (g.name == "POINT")
        for (const C3dParameter& p : g.parameters) screen_carried |= p.name == "X_SCREEN" || p.name == "Y_SCREEN";
  if (!screen_carried) {
    W.String(1, "X_SCREEN", "+X");
    W.String(1, "Y_SCREEN", "+Z");
  }
  carried("POINT", 1);
  W.Group(2, "ANALOG", "Analog data parameters");
  W.Int16s(2, "USED", {na}, true);
  W.Floats(2, "RATE", {float(m.fps * spf)}, true);
  W.Floats(2, "GEN_SCALE", {1.0f}, true);
  if (na > 0) {
    W.StringSeries(2, "LABELS", A->labels);
    std::vector<std::string> ad = A->descriptions, au = A->units;
    ad.resize(na);
    au.resize(na);
    W.StringSeries(2, "DESCRIPTIONS", ad);
    W.StringSeries(2, "UNITS", au);
    W.Floats(2, "SCALE", std::vector<float>(size_t(na), 1.0f));
    W.Int16s(2, "OFFSET", std::vector<int>(size_t(na), 0));
  }
  W.String(2, "FORMAT", "SIGNED");
  W.Int16s(2, "BITS", {16}, true);
  if (na > 0) carried("ANALOG", 2);  // (without analog channels they describe nothing)
  W.Group(3, "TRIAL", "Trial parameters");
  W.Int16s(3, "ACTUAL_START_FIELD", {int(first & 0xffff), int(first >> 16)});
  W.Int16s(3, "ACTUAL_END_FIELD", {int(last & 0xffff), int(last >> 16)});
  carried("TRIAL", 3);
  W.Group(4, "MANUFACTURER", "Writer of this file");
  W.String(4, "COMPANY", "mocap");
  W.String(4, "SOFTWARE", "mocap formats");
  if (opt.other_parameters) {
    int next_id = 5;
    for (const C3dGroup& g : *opt.other_parameters) {
      if (g.name == "POINT" || g.name == "ANALOG" || g.name == "TRIAL" || g.name == "MANUFACTURER") continue;
      if (g.name.empty() || g.name.size() > 127) continue;
      if (next_id > 127) throw Error("C3D writer: more than 127 parameter groups");
      const int gid = next_id++;
      W.Group(gid, g.name, g.description);
      for (const C3dParameter& p : g.parameters) W.Carried(gid, p);
    }
  }
  std::string params = W.Finish();

  const size_t pbytes = 4 + params.size();
  const size_t pblocks = (pbytes + 511) / 512;
  if (pblocks > 255) throw Error("C3D writer: parameter section too large");
  const long data_block = 2 + long(pblocks);
  if (data_block > 32767) throw Error("C3D writer: parameter section too large");
  // Patch POINT:DATA_START (the third record after the group).
  {
    const std::string key = std::string("\x0a\x01") + "DATA_START";
    const size_t at = params.find(key);
    Put16At(&params, at + key.size() + 2 + 2, uint16_t(data_block));
  }

  const size_t frame_bytes = (size_t(nm) * 4 + size_t(na) * spf) * 4;
  std::string o(512 + pblocks * 512, '\0');
  o.reserve(o.size() + frame_bytes * nf + 512);
  o[0] = 2;
  o[1] = 0x50;
  Put16At(&o, 2, uint16_t(nm));
  Put16At(&o, 4, uint16_t(na * spf));
  Put16At(&o, 6, uint16_t(std::min<long>(first, 65535)));
  Put16At(&o, 8, uint16_t(std::min<long>(last, 65535)));
  Put16At(&o, 10, 0);
  PutF32At(&o, 12, float(-rs));
  Put16At(&o, 16, uint16_t(data_block));
  Put16At(&o, 18, uint16_t(spf));
  PutF32At(&o, 20, float(m.fps));
  Put16At(&o, 298, 12345);  // 4-character event labels
  o[512] = 1;
  o[513] = 0x50;
  o[514] = char(pblocks);
  o[515] = 84;  // Intel
  std::memcpy(o.data() + 516, params.data(), params.size());

  std::string data(frame_bytes * nf, '\0');
  char* d = data.data();
  for (long f = 0; frame_bytes > 0 && f < nf; ++f) {
    for (int k = 0; k < nm; ++k) {
      float v[4];
      const size_t i = m.index(int(f), k);
      if (!m.valid(int(f), k)) {
        v[0] = v[1] = v[2] = 0.0f;
        v[3] = -1.0f;
      } else {
        const Eigen::Vector3d& p = m.points[i];
        v[0] = float(p.x() * from_m), v[1] = float(p.y() * from_m), v[2] = float(p.z() * from_m);
        const float r = i < m.residual.size() ? m.residual[i] : 0.0f;
        long byte = r > 0 ? std::clamp(std::lround(r / rs), 1L, 255L) : 0;
        const long cams = i < m.cameras.size() ? long(m.cameras[i] & 0x7f) : 0;
        v[3] = float(cams << 8 | byte);
      }
      std::memcpy(d, v, 16);
      d += 16;
    }
    for (int s = 0; s < na * spf; ++s) {
      const float v = float(A->values[size_t(f) * na * spf + s]);
      std::memcpy(d, &v, 4);
      d += 4;
    }
  }
  o += data;
  o.resize((o.size() + 511) / 512 * 512, '\0');
  return o;
}

void WriteC3d(const std::string& path, const MarkerTrajectories& m, const C3dWriteOptions& opt) {
  WriteFileAtomic(path, C3dToBytes(m, opt));
}

void WriteC3dFile(const std::string& path, const C3dFile& f) {
  C3dWriteOptions o;
  o.descriptions = f.descriptions;
  o.analog = f.analog.num_channels() > 0 ? &f.analog : nullptr;
  o.residual_scale = std::abs(f.point_scale) > 0 ? std::abs(f.point_scale) : 0.0;
  o.first_frame = std::max(1, f.first_frame);
  o.units = f.point_units == "m" ? "m" : "mm";
  o.other_parameters = &f.other_parameters;
  WriteFileAtomic(path, C3dToBytes(f.markers, o));
}

}  // namespace mocap
