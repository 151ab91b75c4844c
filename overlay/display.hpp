#pragma once
// The seam between the renderer and the thing that shows its pictures. A display owns
// the EGL display, context and the surface the renderer draws into; back-ends differ
// only in where the pixels go (an offscreen buffer written to PNG, or a KMS plane).
// The renderer knows nothing of which one it has.
#include <cstdint>
#include <memory>
#include <string>

#include <opencv2/core/mat.hpp>

namespace ostd::overlay {

class Display {
 public:
  virtual ~Display() = default;
  virtual int width() const = 0;   // pixels
  virtual int height() const = 0;  // pixels
  // Makes the display's GL ES 3 context current on the calling thread and binds the
  // framebuffer that will be presented.
  virtual void make_current() = 0;
  // Shows what was drawn since the last present. Returns the CLOCK_MONOTONIC time in
  // microseconds at which the picture was handed to the output.
  virtual int64_t present() = 0;
  // The picture last drawn, as 8-bit RGBA, top row first (reads back from the GPU).
  virtual cv::Mat read_pixels() = 0;
  virtual std::string describe() const = 0;
  // Empty while what present() shows reaches the wearer's eye; otherwise why it does not
  // (a connector unplugged). The picture is still drawn, and shown again once it is back.
  virtual std::string output_problem() const { return {}; }
};

// Back-end "offscreen": Mesa's surfaceless EGL platform with a framebuffer object, so it
// runs with no display server and no GPU (llvmpipe). Throws ostd::Error when EGL or
// GL ES 3 cannot be had, with the EGL error named.
std::unique_ptr<Display> open_offscreen_display(int width, int height);

// Back-end "drm": a KMS connector through GBM + EGL (overlay/drm_display.cpp).
struct DrmOptions {
  std::string driver;     // the DRM driver's name ("vc4", "virtio_gpu"); "" = any
  std::string connector;  // e.g. "HDMI-A-1", "DSI-1", "Virtual-1"; "" = the first connected
  int refresh_hz = 0;     // of the picture-sized mode to prefer; 0 = any
};
// Opens the first card (by driver, never by number) with the connector connected, picks
// the mode of the picture's size if the connector offers it, else its preferred mode
// (the picture then sits in its top left), and checks the configuration with a test-only
// commit before the first frame. present() waits for the page flip and returns its
// CLOCK_MONOTONIC timestamp. Throws ostd::Error naming the cards and connectors it saw.
// A connector that goes away later (a cable pulled) is not an error: present() stops
// committing, output_problem() says so, and when the connector is back its mode is chosen
// again and set with a full modeset.
std::unique_ptr<Display> open_drm_display(const DrmOptions& options, int width, int height);

}  // namespace ostd::overlay
