// open_source(): the one place that knows which URI scheme means which back-end.
#include <string_view>

#include "daemon/capture/file_sources.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/capture/sim_source.hpp"
#include "daemon/capture/v4l2_source.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace {

constexpr std::string_view kAcceptedForms =
    "accepted forms: v4l2:/dev/videoN, images:DIR, video:FILE, sim:";

[[noreturn]] void bad_uri(const std::string& uri, const std::string& why) {
  throw Error("camera source \"" + uri + "\": " + why + "; " + std::string(kAcceptedForms));
}

}  // namespace

std::unique_ptr<FrameSource> open_source(const std::string& uri, const config::CameraConfig& cam,
                                         const config::SimConfig& sim,
                                         const config::TrackingConfig& tracking,
                                         const std::vector<config::LayoutMarker>& layout) {
  const size_t colon = uri.find(':');
  if (colon == std::string::npos) bad_uri(uri, "no scheme");
  const std::string scheme = uri.substr(0, colon);
  const std::string rest = uri.substr(colon + 1);

  if (scheme == "v4l2") {
    // Absolute only: the daemon's working directory is not something a config should
    // depend on, and udev's /dev/v4l/by-id/... links are absolute too.
    if (rest.empty() || rest.front() != '/') bad_uri(uri, "v4l2: needs an absolute device path");
    return std::make_unique<V4l2Source>(rest, cam);
  }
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
    return std::make_unique<SimSource>(cam, sim, tracking, layout);
  }
  bad_uri(uri, "unknown scheme \"" + scheme + "\"");
}

}  // namespace ostd::capture
