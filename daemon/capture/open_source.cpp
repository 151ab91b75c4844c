// open_source(): the one place that knows which URI scheme means which back-end.
#include <string_view>

#include "daemon/capture/file_sources.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/libcamera_source.hpp"
#include "daemon/capture/reconnecting_source.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/capture/v4l2_source.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace {

constexpr std::string_view kAcceptedForms =
    "accepted forms: v4l2:/dev/videoN, libcamera:[CAMERA], images:DIR, video:FILE, sim:";

[[noreturn]] void bad_uri(const std::string& uri, const std::string& why) {
  throw Error("camera source \"" + uri + "\": " + why + "; " + std::string(kAcceptedForms));
}

std::unique_ptr<FrameSource> open_v4l2(const std::string& uri, const config::CameraConfig& cam,
                                       const V4l2Options& options) {
  const std::string device = uri.substr(uri.find(':') + 1);
  // Absolute only: the daemon's working directory is not something a config should
  // depend on, and udev's /dev/v4l/by-id/... links are absolute too.
  if (device.empty() || device.front() != '/') bad_uri(uri, "v4l2: needs an absolute device path");
  return std::make_unique<V4l2Source>(device, cam, options);
}

// libcamera:, libcamera:INDEX or libcamera:ID (see parse_libcamera_camera).
std::unique_ptr<FrameSource> open_libcamera(const std::string& uri, const config::CameraConfig& cam,
                                            const LibcameraOptions& options) {
  return std::make_unique<LibcameraSource>(std::string_view(uri).substr(uri.find(':') + 1), cam,
                                           options);
}

}  // namespace

std::unique_ptr<FrameSource> open_source(const std::string& uri, const config::CameraConfig& cam,
                                         const config::SimConfig& sim,
                                         const config::TrackingConfig& tracking,
                                         const std::vector<config::LayoutMarker>& layout,
                                         const SimTool* tool) {
  const size_t colon = uri.find(':');
  if (colon == std::string::npos) bad_uri(uri, "no scheme");
  const std::string scheme = uri.substr(0, colon);
  const std::string rest = uri.substr(colon + 1);

  if (scheme == "v4l2") return open_v4l2(uri, cam, V4l2Options{});
  if (scheme == "libcamera") return open_libcamera(uri, cam, LibcameraOptions{});
  if (scheme == "images") {
    if (rest.empty()) bad_uri(uri, "images: needs a directory");
    return std::make_unique<ImagesSource>(uri, rest, cam.loop);
  }
  if (scheme == "video") {
    if (rest.empty()) bad_uri(uri, "video: needs a file");
    return std::make_unique<VideoSource>(uri, rest, cam.loop);
  }
  if (scheme == "sim") {
    // Everything about the simulation is in [sim]; text after the colon would be ignored
    // silently, so it is refused instead.
    if (!rest.empty()) bad_uri(uri, "sim: takes no argument (configure it in [sim])");
    return std::make_unique<SimSource>(cam, sim, tracking, layout, tool);
  }
  bad_uri(uri, "unknown scheme \"" + scheme + "\"");
}

std::unique_ptr<FrameSource> open_recovering_source(
    const std::string& uri, const config::CameraConfig& cam, const config::SimConfig& sim,
    const config::TrackingConfig& tracking, const std::vector<config::LayoutMarker>& layout,
    const ReconnectOptions& options, std::ostream& log,
    const std::function<void(FrameSource&)>& on_open, const SimTool* tool) {
  // Only a device can come back; a recorded or simulated source that fails is an input
  // error, reported at once.
  if (uri.starts_with("libcamera:")) {
    LibcameraOptions libcamera;
    libcamera.timeout_ms = options.frame_timeout_ms;
    return std::make_unique<ReconnectingSource>(
        uri, [=] { return open_libcamera(uri, cam, libcamera); }, options, log, on_open);
  }
  if (!uri.starts_with("v4l2:")) {
    std::unique_ptr<FrameSource> source = open_source(uri, cam, sim, tracking, layout, tool);
    if (on_open) on_open(*source);
    return source;
  }
  V4l2Options v4l2;
  v4l2.timeout_ms = options.frame_timeout_ms;
  return std::make_unique<ReconnectingSource>(
      uri, [=] { return open_v4l2(uri, cam, v4l2); }, options, log, on_open);
}

}  // namespace ostd::capture
