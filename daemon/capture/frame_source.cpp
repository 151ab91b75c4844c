#include "daemon/capture/frame_source.hpp"

namespace ostd::capture {

const char* to_string(CameraFault fault) {
  switch (fault) {
    case CameraFault::kDeviceGone:
      return "device gone";
    case CameraFault::kNoFrames:
      return "no frames";
    case CameraFault::kWrongFormat:
      return "wrong format";
    case CameraFault::kFailed:
      break;
  }
  return "camera failed";
}

}  // namespace ostd::capture
