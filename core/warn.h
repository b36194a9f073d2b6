// Warnings: what a reader or a stage worked around and the user should know (a C3D
// header that claims more frames than the file holds, a poor fit). Printed as
// "warning: ..." on stderr unless a program or a test installs its own sink.
#pragma once
#include <functional>
#include <string>

namespace mocap {

using WarningSink = std::function<void(const std::string& message)>;
// Replaces the sink (an empty function restores stderr); returns the previous one.
WarningSink SetWarningSink(WarningSink sink);
void Warn(const std::string& message);

}  // namespace mocap
