// libFuzzer target: the ASF reader and, on the text after a line "::AMC", the AMC
// reader against that skeleton; then the conversion to Skeleton + Motion and back.
#include <string_view>

#include "core/error.h"
#include "formats/asf_amc.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  const size_t cut = all.find("\n::AMC\n");
  const std::string_view asf_text = all.substr(0, cut);
  const std::string_view amc_text = cut == std::string_view::npos ? std::string_view() : all.substr(cut + 7);
  try {
    const mocap::AsfSkeleton asf = mocap::ParseAsf(asf_text, "fuzz.asf");
    (void)mocap::AsfToString(asf);
    const mocap::AmcMotion amc = mocap::ParseAmc(amc_text, "fuzz.amc", asf);
    if (amc.values.size() < 20000) {
      mocap::Skeleton s;
      mocap::Motion m;
      mocap::AsfAmcToMotion(asf, amc, {}, &s, &m);
      mocap::AsfSkeleton a2;
      mocap::AmcMotion m2;
      mocap::MotionToAsfAmc(s, m, {}, &a2, &m2);
      (void)mocap::AmcToString(a2, m2);
    }
  } catch (const mocap::Error&) {
  }
  return 0;
}
