// Back-end "drm": the picture on a KMS connector through GBM and EGL, as kmscube does it.
// The renderer draws into a framebuffer object of the microdisplay's size (as with the
// offscreen back-end, so both draw the same pixels); present() copies it 1:1 into the top
// left of a GBM scanout buffer, commits that buffer with an atomic commit, waits for the
// flip, and returns the flip's CLOCK_MONOTONIC timestamp: when the picture really went
// on screen. At most one commit is in flight, and a buffer goes back to GBM only once
// its successor is on screen, so nothing is ever drawn into a buffer being scanned out.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>
#include <fcntl.h>
#include <gbm.h>
#include <poll.h>
#include <unistd.h>
#include <xf86drm.h>
#include <xf86drmMode.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"
#include "overlay/display.hpp"
#include "overlay/picture_buffer.hpp"

namespace ostd::overlay {
namespace {

// How long a page flip may take before the display counts as stuck: many refreshes.
constexpr int kFlipTimeoutMs = 1000;

std::string egl_failure(const std::string& call) {
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%04x", static_cast<unsigned>(eglGetError()));
  return call + " failed (EGL error " + hex + ")";
}

std::string connector_name(const drmModeConnector& c) {
  const char* type = drmModeGetConnectorTypeName(c.connector_type);
  return std::string(type != nullptr ? type : "Unknown") + "-" +
         std::to_string(c.connector_type_id);
}

std::string mode_text(const drmModeModeInfo& m) {
  return std::to_string(m.hdisplay) + "x" + std::to_string(m.vdisplay) + "@" +
         std::to_string(m.vrefresh);
}

// A KMS object's property id by name; 0 when it has none of that name.
uint32_t property_id(int fd, uint32_t object, uint32_t type, const char* name) {
  drmModeObjectProperties* props = drmModeObjectGetProperties(fd, object, type);
  if (props == nullptr) return 0;
  uint32_t id = 0;
  for (uint32_t i = 0; i < props->count_props && id == 0; ++i) {
    drmModePropertyRes* p = drmModeGetProperty(fd, props->props[i]);
    if (p != nullptr && std::strcmp(p->name, name) == 0) id = p->prop_id;
    drmModeFreeProperty(p);
  }
  drmModeFreeObjectProperties(props);
  return id;
}

struct Candidate {
  std::string path;
  std::string driver;
  int fd = -1;
};

class DrmDisplay final : public Display {
 public:
  DrmDisplay(const DrmOptions& options, int width, int height)
      : width_(width), height_(height), options_(options) {
    try {
      open_kms();
      open_egl();
    } catch (...) {
      close();
      throw;
    }
  }
  ~DrmDisplay() override { close(); }
  DrmDisplay(const DrmDisplay&) = delete;
  DrmDisplay& operator=(const DrmDisplay&) = delete;

  int width() const override { return width_; }
  int height() const override { return height_; }

  void make_current() override {
    if (eglGetCurrentContext() != context_ &&
        eglMakeCurrent(egl_, surface_, surface_, context_) != EGL_TRUE) {
      throw Error("drm display: " + egl_failure("eglMakeCurrent"));
    }
    glBindFramebuffer(GL_FRAMEBUFFER, picture_.framebuffer());
  }

  int64_t present() override {
    make_current();
    if (!connector_present()) return monotonic_us();
    // The picture 1:1 into the top left of the scanout buffer, the rest black. GL's rows
    // count from the bottom, so the top left is at mode height − picture height.
    glBindFramebuffer(GL_READ_FRAMEBUFFER, picture_.framebuffer());
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    glViewport(0, 0, mode_.hdisplay, mode_.vdisplay);
    glClearColor(0, 0, 0, 1);
    glClear(GL_COLOR_BUFFER_BIT);
    const int top = mode_.vdisplay - height_;
    glBlitFramebuffer(0, 0, width_, height_, 0, top, width_, top + height_, GL_COLOR_BUFFER_BIT,
                      GL_NEAREST);
    if (eglSwapBuffers(egl_, surface_) != EGL_TRUE) {
      throw Error("drm display: " + egl_failure("eglSwapBuffers"));
    }
    gbm_bo* next = gbm_surface_lock_front_buffer(gbm_surface_);
    if (next == nullptr) throw Error("drm display: gbm_surface_lock_front_buffer failed");
    int64_t shown = 0;
    try {
      shown = commit(framebuffer_of(next));
    } catch (const Error&) {
      gbm_surface_release_buffer(gbm_surface_, next);
      // Unplugged between the check and the commit: not an error, as above.
      if (!connector_present()) return monotonic_us();
      throw;
    }
    // The previous buffer is off screen now: GBM may hand it out for drawing again.
    if (front_ != nullptr) gbm_surface_release_buffer(gbm_surface_, front_);
    front_ = next;
    ++frames_;
    glBindFramebuffer(GL_FRAMEBUFFER, picture_.framebuffer());
    return shown;
  }

  cv::Mat read_pixels() override {
    make_current();
    return picture_.read_pixels("drm display");
  }

  std::string describe() const override {
    std::ostringstream out;
    out << "drm " << driver_ << " " << card_ << " " << connector_ << " " << mode_text(mode_) << " ("
        << renderer_ << "), picture " << width_ << "x" << height_ << " at its top left, "
        << (monotonic_flips_ ? "flip timestamps" : "commit times") << ", " << frames_
        << " frames presented";
    if (reconnects_ > 0) out << ", connector back " << reconnects_ << " times";
    return out.str();
  }

  std::string output_problem() const override { return problem_; }

 private:
  // Whether the connector is there to commit to, from the kernel's last probe (no new
  // probe: that can take a DDC read's time; hot-plug interrupts and the kernel's own
  // polling keep the state current). When it comes back, its mode is chosen again, and
  // the next commit is a full modeset, as after a cable was pulled the sink may have been
  // reset or be another one.
  bool connector_present() {
    drmModeConnector* c = drmModeGetConnectorCurrent(fd_, connector_id_);
    const bool connected =
        c != nullptr && c->connection == DRM_MODE_CONNECTED && c->count_modes > 0;
    if (!connected) {
      problem_ = "connector " + connector_ + " on " + card_ +
                 " is disconnected; the picture is shown again when it is back";
    } else if (!problem_.empty()) {
      const drmModeModeInfo before = mode_;
      if (!pick_mode(*c)) {
        problem_ = "connector " + connector_ + " is back but offers no mode of at least " +
                   std::to_string(width_) + "x" + std::to_string(height_);
      } else {
        if (mode_.hdisplay != before.hdisplay || mode_.vdisplay != before.vdisplay) {
          make_scanout_surface();
        }
        if (mode_blob_ != 0) drmModeDestroyPropertyBlob(fd_, mode_blob_);
        mode_blob_ = 0;
        if (drmModeCreatePropertyBlob(fd_, &mode_, sizeof mode_, &mode_blob_) != 0) {
          drmModeFreeConnector(c);
          throw Error("drm display: cannot make the mode blob: " +
                      std::string(std::strerror(errno)));
        }
        mode_set_ = false;
        problem_.clear();
        ++reconnects_;
      }
    }
    drmModeFreeConnector(c);
    return problem_.empty();
  }

  // The card: by driver name when one is asked for, else the first that has the
  // connector; never by its number, which moves between boards and kernels.
  void open_kms() {
    std::vector<std::string> cards;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator("/dev/dri", ec)) {
      if (e.path().filename().string().starts_with("card")) cards.push_back(e.path().string());
    }
    std::sort(cards.begin(), cards.end());
    std::string seen;
    for (const std::string& path : cards) {
      const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
      if (fd < 0) continue;
      drmVersion* v = drmGetVersion(fd);
      const std::string driver = v != nullptr ? v->name : "?";
      drmFreeVersion(v);
      if (!seen.empty()) seen += ", ";
      seen += path;
      seen += " (" + driver + ")";
      if ((!options_.driver.empty() && driver != options_.driver) || !pick_connector(fd)) {
        ::close(fd);
        continue;
      }
      fd_ = fd;
      card_ = path;
      driver_ = driver;
      break;
    }
    if (fd_ < 0) {
      throw Error("drm display: no KMS card with " +
                  (options_.connector.empty() ? std::string("a connected connector")
                                              : "connector " + options_.connector) +
                  (options_.driver.empty() ? "" : " on driver " + options_.driver) + "; cards: " +
                  (seen.empty() ? "none in /dev/dri" : seen) + "; connectors: " + connectors_seen_);
    }
    uint64_t cap = 0;
    monotonic_flips_ = drmGetCap(fd_, DRM_CAP_TIMESTAMP_MONOTONIC, &cap) == 0 && cap == 1;
    if (drmSetClientCap(fd_, DRM_CLIENT_CAP_UNIVERSAL_PLANES, 1) != 0 ||
        drmSetClientCap(fd_, DRM_CLIENT_CAP_ATOMIC, 1) != 0) {
      throw Error("drm display: " + card_ + " (" + driver_ + ") has no atomic modesetting");
    }
    find_plane();
    props_ = {property_id(fd_, connector_id_, DRM_MODE_OBJECT_CONNECTOR, "CRTC_ID"),
              property_id(fd_, crtc_id_, DRM_MODE_OBJECT_CRTC, "MODE_ID"),
              property_id(fd_, crtc_id_, DRM_MODE_OBJECT_CRTC, "ACTIVE"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "FB_ID"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "CRTC_ID"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "SRC_X"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "SRC_Y"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "SRC_W"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "SRC_H"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "CRTC_X"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "CRTC_Y"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "CRTC_W"),
              property_id(fd_, plane_id_, DRM_MODE_OBJECT_PLANE, "CRTC_H")};
    for (const uint32_t id : props_) {
      if (id == 0) throw Error("drm display: " + card_ + " lacks a standard KMS property");
    }
    if (drmModeCreatePropertyBlob(fd_, &mode_, sizeof mode_, &mode_blob_) != 0) {
      throw Error("drm display: cannot make the mode blob: " + std::string(std::strerror(errno)));
    }
  }

  bool pick_connector(int fd) {
    drmModeRes* res = drmModeGetResources(fd);
    if (res == nullptr) return false;  // not a KMS device (a render-only GPU)
    bool found = false;
    for (int i = 0; i < res->count_connectors && !found; ++i) {
      drmModeConnector* c = drmModeGetConnector(fd, res->connectors[i]);
      if (c == nullptr) continue;
      const std::string name = connector_name(*c);
      if (!connectors_seen_.empty()) connectors_seen_ += ", ";
      connectors_seen_ += name;
      if (c->connection == DRM_MODE_CONNECTED) connectors_seen_ += " (connected)";
      if (c->connection == DRM_MODE_CONNECTED && c->count_modes > 0 &&
          (options_.connector.empty() || options_.connector == name) && pick_mode(*c)) {
        // The CRTC: the current encoder's, else the first one an encoder can drive.
        uint32_t crtc = 0;
        for (int e = 0; e < c->count_encoders && crtc == 0; ++e) {
          drmModeEncoder* enc = drmModeGetEncoder(fd, c->encoders[e]);
          if (enc == nullptr) continue;
          for (int k = 0; k < res->count_crtcs; ++k) {
            if (enc->possible_crtcs & (1u << k)) {
              crtc = res->crtcs[k];
              crtc_index_ = k;
              break;
            }
          }
          drmModeFreeEncoder(enc);
        }
        if (crtc != 0) {
          connector_id_ = c->connector_id;
          connector_ = name;
          crtc_id_ = crtc;
          found = true;
        }
      }
      drmModeFreeConnector(c);
    }
    drmModeFreeResources(res);
    return found;
  }

  // The microdisplay's own mode when the connector offers it (the picture's size, at
  // options_.refresh_hz if given), else the connector's preferred mode.
  bool pick_mode(const drmModeConnector& c) {
    const drmModeModeInfo* chosen = nullptr;
    for (int i = 0; i < c.count_modes; ++i) {
      const drmModeModeInfo& m = c.modes[i];
      if (m.hdisplay == width_ && m.vdisplay == height_ &&
          (options_.refresh_hz == 0 || static_cast<int>(m.vrefresh) == options_.refresh_hz)) {
        chosen = &m;
        break;
      }
    }
    for (int i = 0; i < c.count_modes && chosen == nullptr; ++i) {
      if (c.modes[i].type & DRM_MODE_TYPE_PREFERRED) chosen = &c.modes[i];
    }
    if (chosen == nullptr) chosen = &c.modes[0];
    if (chosen->hdisplay < width_ || chosen->vdisplay < height_) return false;
    mode_ = *chosen;
    return true;
  }

  void find_plane() {
    drmModePlaneRes* planes = drmModeGetPlaneResources(fd_);
    if (planes == nullptr) throw Error("drm display: " + card_ + " lists no planes");
    for (uint32_t i = 0; i < planes->count_planes && plane_id_ == 0; ++i) {
      drmModePlane* p = drmModeGetPlane(fd_, planes->planes[i]);
      if (p == nullptr) continue;
      if (p->possible_crtcs & (1u << crtc_index_)) {
        drmModeObjectProperties* props =
            drmModeObjectGetProperties(fd_, p->plane_id, DRM_MODE_OBJECT_PLANE);
        for (uint32_t k = 0; props != nullptr && k < props->count_props; ++k) {
          drmModePropertyRes* prop = drmModeGetProperty(fd_, props->props[k]);
          if (prop != nullptr && std::strcmp(prop->name, "type") == 0 &&
              props->prop_values[k] == DRM_PLANE_TYPE_PRIMARY) {
            plane_id_ = p->plane_id;
          }
          drmModeFreeProperty(prop);
        }
        drmModeFreeObjectProperties(props);
      }
      drmModeFreePlane(p);
    }
    drmModeFreePlaneResources(planes);
    if (plane_id_ == 0) throw Error("drm display: no primary plane for " + connector_);
  }

  // The GBM surface of the mode's size and its EGL window surface, made current; an
  // earlier pair (of another mode) is let go first. The context, and with it every
  // texture and buffer of the renderer, stays.
  void make_scanout_surface() {
    if (surface_ != EGL_NO_SURFACE) {
      eglMakeCurrent(egl_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_);
      eglDestroySurface(egl_, surface_);
      surface_ = EGL_NO_SURFACE;
    }
    if (front_ != nullptr) gbm_surface_release_buffer(gbm_surface_, front_);
    front_ = nullptr;
    if (gbm_surface_ != nullptr) gbm_surface_destroy(gbm_surface_);
    gbm_surface_ = gbm_surface_create(gbm_, mode_.hdisplay, mode_.vdisplay, GBM_FORMAT_XRGB8888,
                                      GBM_BO_USE_SCANOUT | GBM_BO_USE_RENDERING);
    if (gbm_surface_ == nullptr) throw Error("drm display: gbm_surface_create failed");
    if (context_ == EGL_NO_CONTEXT) return;  // open_egl() makes the window surface
    surface_ = eglCreateWindowSurface(egl_, config_,
                                      reinterpret_cast<EGLNativeWindowType>(gbm_surface_), nullptr);
    if (surface_ == EGL_NO_SURFACE) {
      throw Error("drm display: " + egl_failure("eglCreateWindowSurface"));
    }
    if (eglMakeCurrent(egl_, surface_, surface_, context_) != EGL_TRUE) {
      throw Error("drm display: " + egl_failure("eglMakeCurrent"));
    }
  }

  void open_egl() {
    gbm_ = gbm_create_device(fd_);
    if (gbm_ == nullptr) throw Error("drm display: gbm_create_device failed on " + card_);
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (get_platform_display == nullptr) throw Error("drm display: no eglGetPlatformDisplayEXT");
    egl_ = get_platform_display(EGL_PLATFORM_GBM_KHR, gbm_, nullptr);
    if (egl_ == EGL_NO_DISPLAY || eglInitialize(egl_, nullptr, nullptr) != EGL_TRUE) {
      throw Error("drm display: " + egl_failure("eglInitialize(EGL_PLATFORM_GBM_KHR)"));
    }
    if (eglBindAPI(EGL_OPENGL_ES_API) != EGL_TRUE) {
      throw Error("drm display: " + egl_failure("eglBindAPI"));
    }
    // The config whose native visual is the scanout buffers' format.
    const EGLint attributes[] = {EGL_SURFACE_TYPE,
                                 EGL_WINDOW_BIT,
                                 EGL_RED_SIZE,
                                 8,
                                 EGL_GREEN_SIZE,
                                 8,
                                 EGL_BLUE_SIZE,
                                 8,
                                 EGL_RENDERABLE_TYPE,
                                 EGL_OPENGL_ES3_BIT,
                                 EGL_NONE};
    EGLint count = 0;
    eglChooseConfig(egl_, attributes, nullptr, 0, &count);
    std::vector<EGLConfig> configs(static_cast<size_t>(std::max(count, 0)));
    eglChooseConfig(egl_, attributes, configs.data(), count, &count);
    for (EGLConfig c : configs) {
      EGLint visual = 0;
      if (eglGetConfigAttrib(egl_, c, EGL_NATIVE_VISUAL_ID, &visual) &&
          static_cast<uint32_t>(visual) == GBM_FORMAT_XRGB8888) {
        config_ = c;
        break;
      }
    }
    if (config_ == nullptr) throw Error("drm display: no GL ES 3 config for XRGB8888 scanout");
    const EGLint context_attributes[] = {EGL_CONTEXT_CLIENT_VERSION, 3, EGL_NONE};
    context_ = eglCreateContext(egl_, config_, EGL_NO_CONTEXT, context_attributes);
    if (context_ == EGL_NO_CONTEXT) throw Error("drm display: " + egl_failure("eglCreateContext"));
    make_scanout_surface();
    const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    renderer_ = renderer != nullptr ? renderer : "unknown renderer";
    picture_.create(width_, height_, "drm display", renderer_);
  }

  // One KMS framebuffer per GBM buffer, made once and kept in the buffer's user data.
  uint32_t framebuffer_of(gbm_bo* bo) {
    if (void* data = gbm_bo_get_user_data(bo)) {
      return static_cast<uint32_t>(reinterpret_cast<uintptr_t>(data));
    }
    uint32_t handles[4] = {gbm_bo_get_handle(bo).u32, 0, 0, 0};
    uint32_t strides[4] = {gbm_bo_get_stride(bo), 0, 0, 0};
    uint32_t offsets[4] = {0, 0, 0, 0};
    uint32_t fb = 0;
    if (drmModeAddFB2(fd_, gbm_bo_get_width(bo), gbm_bo_get_height(bo), GBM_FORMAT_XRGB8888,
                      handles, strides, offsets, &fb, 0) != 0) {
      throw Error("drm display: drmModeAddFB2 failed: " + std::string(std::strerror(errno)));
    }
    // Freed with the buffer, when GBM lets it go (the surface's destruction at the latest).
    gbm_bo_set_user_data(
        bo, reinterpret_cast<void*>(static_cast<uintptr_t>(fb)), [](gbm_bo* b, void* data) {
          const int card = gbm_device_get_fd(gbm_bo_get_device(b));
          drmModeRmFB(card, static_cast<uint32_t>(reinterpret_cast<uintptr_t>(data)));
        });
    return fb;
  }

  // Commits `fb` on the plane and waits for it to be on screen; returns when it was.
  int64_t commit(uint32_t fb) {
    drmModeAtomicReq* req = drmModeAtomicAlloc();
    uint32_t flags = DRM_MODE_PAGE_FLIP_EVENT;
    if (!mode_set_) {
      // The first commit sets the mode, after a test-only commit that changes nothing,
      // so an impossible configuration is named before the screen flickers.
      drmModeAtomicAddProperty(req, connector_id_, props_[0], crtc_id_);
      drmModeAtomicAddProperty(req, crtc_id_, props_[1], mode_blob_);
      drmModeAtomicAddProperty(req, crtc_id_, props_[2], 1);
      flags |= DRM_MODE_ATOMIC_ALLOW_MODESET;
    }
    const uint64_t w = mode_.hdisplay, h = mode_.vdisplay;
    const uint64_t plane_values[] = {fb, crtc_id_, 0, 0, w << 16, h << 16, 0, 0, w, h};
    for (size_t i = 0; i < 10; ++i)
      drmModeAtomicAddProperty(req, plane_id_, props_[3 + i], plane_values[i]);
    if (!mode_set_) {
      if (drmModeAtomicCommit(fd_, req, DRM_MODE_ATOMIC_TEST_ONLY | DRM_MODE_ATOMIC_ALLOW_MODESET,
                              nullptr) != 0) {
        const int e = errno;
        drmModeAtomicFree(req);
        throw Error("drm display: the test commit of " + connector_ + " " + mode_text(mode_) +
                    " on " + card_ + " was refused: " + std::strerror(e));
      }
    }
    const int r = drmModeAtomicCommit(fd_, req, flags, this);
    const int e = errno;
    drmModeAtomicFree(req);
    if (r != 0) {
      throw Error(
          "drm display: commit on " + connector_ + " failed: " + std::strerror(e) +
          (e == EACCES || e == EPERM ? " (another program is DRM master of " + card_ + ")" : ""));
    }
    mode_set_ = true;
    return wait_for_flip();
  }

  int64_t wait_for_flip() {
    flip_us_ = 0;
    flipped_ = false;
    drmEventContext events{};
    events.version = 2;
    events.page_flip_handler = [](int, unsigned, unsigned sec, unsigned usec, void* self) {
      auto* d = static_cast<DrmDisplay*>(self);
      d->flipped_ = true;
      d->flip_us_ = int64_t{sec} * 1000000 + usec;
    };
    const int64_t deadline = monotonic_us() + int64_t{kFlipTimeoutMs} * 1000;
    while (!flipped_) {
      const int64_t left = deadline - monotonic_us();
      pollfd p{fd_, POLLIN, 0};
      if (left <= 0 || ::poll(&p, 1, static_cast<int>(left / 1000) + 1) == 0) {
        throw Error("drm display: no page flip on " + connector_ + " within " +
                    std::to_string(kFlipTimeoutMs) + " ms");
      }
      if (p.revents & POLLIN) drmHandleEvent(fd_, &events);
    }
    return monotonic_flips_ && flip_us_ > 0 ? flip_us_ : monotonic_us();
  }

  void close() noexcept {
    if (egl_ != EGL_NO_DISPLAY) {
      if (context_ != EGL_NO_CONTEXT &&
          eglMakeCurrent(egl_, surface_, surface_, context_) == EGL_TRUE) {
        picture_.release();
      }
      eglMakeCurrent(egl_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      if (context_ != EGL_NO_CONTEXT) eglDestroyContext(egl_, context_);
      if (surface_ != EGL_NO_SURFACE) eglDestroySurface(egl_, surface_);
      eglTerminate(egl_);
    }
    if (front_ != nullptr && gbm_surface_ != nullptr)
      gbm_surface_release_buffer(gbm_surface_, front_);
    if (gbm_surface_ != nullptr) gbm_surface_destroy(gbm_surface_);
    if (gbm_ != nullptr) gbm_device_destroy(gbm_);
    if (mode_blob_ != 0) drmModeDestroyPropertyBlob(fd_, mode_blob_);
    if (fd_ >= 0) ::close(fd_);
    egl_ = EGL_NO_DISPLAY;
    fd_ = -1;
  }

  int width_, height_;
  DrmOptions options_;
  int fd_ = -1;
  std::string card_, driver_, connector_, connectors_seen_;
  uint32_t connector_id_ = 0, crtc_id_ = 0, plane_id_ = 0, mode_blob_ = 0;
  int crtc_index_ = 0;
  drmModeModeInfo mode_{};
  std::array<uint32_t, 13> props_{};
  bool monotonic_flips_ = false;
  bool mode_set_ = false;
  gbm_device* gbm_ = nullptr;
  gbm_surface* gbm_surface_ = nullptr;
  gbm_bo* front_ = nullptr;  // on screen now
  EGLDisplay egl_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  EGLSurface surface_ = EGL_NO_SURFACE;
  EGLConfig config_ = nullptr;
  PictureBuffer picture_;
  std::string renderer_;
  bool flipped_ = false;
  int64_t flip_us_ = 0;
  int64_t frames_ = 0;
  std::string problem_;  // why the picture does not reach the connector; "" when it does
  int reconnects_ = 0;
};

}  // namespace

std::unique_ptr<Display> open_drm_display(const DrmOptions& options, int width, int height) {
  return std::make_unique<DrmDisplay>(options, width, height);
}

}  // namespace ostd::overlay
