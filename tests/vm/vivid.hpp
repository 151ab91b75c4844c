#pragma once
// The kernel's vivid driver as a camera for the guest tests: its nodes found by what
// they are (never by number), its HDMI output looped into its HDMI input, and a writer
// that streams pictures into the output from a thread, so that whatever reads the
// capture node (V4l2Source, the ostd daemon) sees them through ordinary V4L2 streaming.
// See the kernel's Documentation/admin-guide/media/vivid.rst, "Video Looping".
#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace ostd::vm {

struct VividNodes {
  std::string capture;  // e.g. /dev/video0
  std::string output;
  bool multiplanar = false;
};

// The capture and output nodes of vivid instance `instance` (bus "platform:vivid-00N"),
// or std::nullopt when that instance is not loaded.
std::optional<VividNodes> find_vivid(int instance);

// An open V4L2 node with the few calls the tests need; throws std::runtime_error naming
// the node and the call that failed.
class V4l2Node {
 public:
  explicit V4l2Node(const std::string& path);
  ~V4l2Node();
  V4l2Node(const V4l2Node&) = delete;
  V4l2Node& operator=(const V4l2Node&) = delete;

  int fd() const { return fd_; }
  const std::string& path() const { return path_; }
  // A control by its name as the driver gives it ("OSD Text Mode", "Gain").
  uint32_t control_id(const std::string& name) const;
  int32_t get_control(const std::string& name) const;
  void set_control(const std::string& name, int32_t value) const;
  // The index of a menu control's item by its name.
  int32_t menu_index(const std::string& control, const std::string& item) const;
  void press(const std::string& button) const { set_control(button, 1); }

 private:
  std::string path_;
  int fd_ = -1;
};

// Sets instance `instance`'s HDMI output and input to the same progressive DV timings of
// width × height (what vivid's loop requires), connects the input to the output, and
// turns the capture's on-screen text off so the looped picture arrives unchanged.
void loop_hdmi(const VividNodes& nodes, int instance, int width, int height);

// Streams a grey picture (as YUYV, chroma neutral) into a vivid output node at the
// output's own pace until destroyed. show() replaces the picture from the next buffer on.
class LoopWriter {
 public:
  // `buffers`: output buffers queued; fewer means a picture that changes arrives sooner.
  LoopWriter(const VividNodes& nodes, int width, int height, int buffers = 4);
  ~LoopWriter();
  LoopWriter(const LoopWriter&) = delete;
  LoopWriter& operator=(const LoopWriter&) = delete;

  void show(const cv::Mat& gray);
  // Asked for the picture of every buffer from now on (the scene as it is at that
  // moment), instead of the one given to show().
  void render_with(std::function<cv::Mat()> scene);
  uint64_t written() const { return written_.load(); }
  // Why the writer stopped, if it did (the device went away, say); empty while it runs.
  std::string error() const;

 private:
  void run();

  VividNodes nodes_;
  int width_, height_;
  int fd_ = -1;
  uint32_t type_ = 0;
  struct Mapped {
    void* data = nullptr;
    size_t length = 0;
  };
  std::vector<Mapped> buffers_;
  uint32_t bytes_per_line_ = 0;
  mutable std::mutex mutex_;
  cv::Mat picture_;
  std::function<cv::Mat()> scene_;
  std::string error_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> written_{0};
  std::thread thread_;
};

}  // namespace ostd::vm
