// The suite's version.
#pragma once
namespace mocap {
const char* Version();
}  // namespace mocap
