#include <iostream>

#include <opencv2/core.hpp>

#include "daemon/commands/commands.hpp"
#include "daemon/commands/pose_json.hpp"
#include "daemon/common/error.hpp"
#include "daemon/runtime/frame_loop.hpp"
#include "daemon/runtime/output_devices.hpp"
#include "daemon/runtime/session.hpp"

namespace ostd::commands {

int render_command(const RenderArgs& args) {
  try {
    const runtime::Session session = runtime::load_session(args.config);
    const Eigen::Matrix4d T_cam_marker = read_pose_file(args.pose);
    // Always offscreen: the picture is wanted in a file, whatever the box shows.
    config::DisplayConfig display_config = session.config.display;
    display_config.backend = "offscreen";
    std::unique_ptr<overlay::Display> display =
        runtime::open_display(display_config, session.calibration);
    overlay::Renderer renderer(*display, session.scene, session.volume);
    display->make_current();
    overlay::DrawParams params;
    params.state = overlay::TrackingState::kTracking;
    params.brightness = session.config.display.brightness;
    params.P_display_marker = model::display_projection(session.calibration, T_cam_marker);
    // In front of the camera but behind the eye (the eye←camera transform moves it past
    // the eye's plane): nothing can be drawn either.
    const Eigen::Vector2d origin =
        model::project_to_display(session.calibration, T_cam_marker, Eigen::Vector3d::Zero());
    if (!origin.allFinite()) {
      throw Error(args.pose.string() +
                  ": T_cam_marker puts the marker behind the eye of the calibration " +
                  session.config.calibration_file.string() + "; nothing could be drawn");
    }
    renderer.draw(params);
    display->present();
    runtime::write_png_atomically(args.out, display->read_pixels());
    return 0;
  } catch (const Error& e) {
    std::cerr << "ostd render: " << e.what() << std::endl;
  } catch (const cv::Exception& e) {
    std::cerr << "ostd render: OpenCV: " << e.what() << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "ostd render: " << e.what() << std::endl;
  }
  return 1;
}

}  // namespace ostd::commands
