#pragma once
// ioctl() for V4L2 calls, retried when a signal interrupts it: the daemon handles SIGTERM
// and SIGHUP, and an interrupted DQBUF must not look like a camera failure.
#include <linux/videodev2.h>
#include <sys/ioctl.h>

#include <cerrno>
#include <cstdint>

namespace ostd::capture {

inline int xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

// A v4l2_buffer of an mmap queue, with room for the planes of a multi-planar one (which
// VIDIOC_QUERYBUF and DQBUF fill in). Not copyable: the buffer points into itself.
struct MmapBuffer {
  MmapBuffer(uint32_t type, bool multiplanar, uint32_t num_planes, uint32_t index = 0) {
    buffer.type = type;
    buffer.memory = V4L2_MEMORY_MMAP;
    buffer.index = index;
    if (multiplanar) {
      buffer.m.planes = planes;
      buffer.length = num_planes;
    }
  }
  MmapBuffer(const MmapBuffer&) = delete;
  MmapBuffer& operator=(const MmapBuffer&) = delete;

  v4l2_plane planes[VIDEO_MAX_PLANES]{};
  v4l2_buffer buffer{};
};

}  // namespace ostd::capture
