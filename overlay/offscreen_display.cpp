// Back-end "offscreen": a GL ES 3 context with no window, drawing into a framebuffer
// object. It runs on a development machine or in CI with no display server and no GPU
// (Mesa's llvmpipe), and its pictures are read back for tests and for `ostd --png`.
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>

#include <cstdio>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"
#include "overlay/display.hpp"
#include "overlay/picture_buffer.hpp"

namespace ostd::overlay {
namespace {

const char* egl_error_name(EGLint code) {
  switch (code) {
    case EGL_SUCCESS:
      return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_CURRENT_SURFACE:
      return "EGL_BAD_CURRENT_SURFACE";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_NATIVE_PIXMAP:
      return "EGL_BAD_NATIVE_PIXMAP";
    case EGL_BAD_NATIVE_WINDOW:
      return "EGL_BAD_NATIVE_WINDOW";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE:
      return "EGL_BAD_SURFACE";
    case EGL_CONTEXT_LOST:
      return "EGL_CONTEXT_LOST";
    default:
      return "unknown EGL error";
  }
}

// "eglInitialize failed: EGL_NOT_INITIALIZED (0x3001)", with the error EGL holds now.
std::string egl_failure(const std::string& call) {
  const EGLint code = eglGetError();
  char hex[16];
  std::snprintf(hex, sizeof hex, "0x%04x", static_cast<unsigned>(code));
  return call + " failed: " + egl_error_name(code) + " (" + hex + ")";
}

bool has_extension(const char* list, std::string_view name) {
  if (list == nullptr) return false;
  std::string_view rest(list);
  while (!rest.empty()) {
    const size_t end = rest.find(' ');
    if (rest.substr(0, end) == name) return true;
    if (end == std::string_view::npos) break;
    rest.remove_prefix(end + 1);
  }
  return false;
}

// EGL hands every caller the same EGLDisplay for the same platform, and eglTerminate is
// not reference counted: two offscreen displays alive at once (tests do this) must not
// terminate it under each other, so the last one out terminates.
std::mutex g_display_mutex;
std::map<EGLDisplay, int> g_display_users;

bool acquire_egl_display(EGLDisplay display, std::string& why) {
  std::lock_guard lock(g_display_mutex);
  int& users = g_display_users[display];
  if (users == 0 && eglInitialize(display, nullptr, nullptr) != EGL_TRUE) {
    why = egl_failure("eglInitialize");
    g_display_users.erase(display);
    return false;
  }
  ++users;
  return true;
}

void release_egl_display(EGLDisplay display) {
  std::lock_guard lock(g_display_mutex);
  auto it = g_display_users.find(display);
  if (it == g_display_users.end()) return;
  if (--it->second == 0) {
    eglTerminate(display);
    g_display_users.erase(it);
  }
}

// Mesa's surfaceless platform: no window system at all, so it works under systemd, in
// CI and in containers. Returns EGL_NO_DISPLAY and says why when it cannot be had.
EGLDisplay open_surfaceless(std::string& why) {
  const char* client_extensions = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!has_extension(client_extensions, "EGL_MESA_platform_surfaceless")) {
    why = "EGL_MESA_platform_surfaceless is not offered";
    return EGL_NO_DISPLAY;
  }
  auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (get_platform_display == nullptr) {
    why = "eglGetPlatformDisplayEXT is missing";
    return EGL_NO_DISPLAY;
  }
  EGLDisplay display =
      get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  if (display == EGL_NO_DISPLAY) {
    why = egl_failure("eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA)");
    return EGL_NO_DISPLAY;
  }
  if (!acquire_egl_display(display, why)) return EGL_NO_DISPLAY;
  return display;
}

// The fallback: whatever platform EGL_DEFAULT_DISPLAY means to this EGL, with a pbuffer
// to make the context current on when surfaceless contexts are not supported.
EGLDisplay open_default(std::string& why) {
  EGLDisplay display = eglGetDisplay(EGL_DEFAULT_DISPLAY);
  if (display == EGL_NO_DISPLAY) {
    why = egl_failure("eglGetDisplay(EGL_DEFAULT_DISPLAY)");
    return EGL_NO_DISPLAY;
  }
  if (!acquire_egl_display(display, why)) return EGL_NO_DISPLAY;
  return display;
}

class OffscreenDisplay final : public Display {
 public:
  OffscreenDisplay(int width, int height) : width_(width), height_(height) {
    if (width <= 0 || height <= 0) {
      throw Error("offscreen display: size " + std::to_string(width) + "x" +
                  std::to_string(height) + " is not positive");
    }
    try {
      open();
    } catch (...) {
      close();
      throw;
    }
  }

  ~OffscreenDisplay() override { close(); }

  OffscreenDisplay(const OffscreenDisplay&) = delete;
  OffscreenDisplay& operator=(const OffscreenDisplay&) = delete;

  int width() const override { return width_; }
  int height() const override { return height_; }

  void make_current() override {
    if (eglGetCurrentContext() != context_ &&
        eglMakeCurrent(display_, surface_, surface_, context_) != EGL_TRUE) {
      throw Error("offscreen display: " + egl_failure("eglMakeCurrent"));
    }
    glBindFramebuffer(GL_FRAMEBUFFER, picture_.framebuffer());
  }

  int64_t present() override {
    make_current();
    // Nothing is scanned out; "presented" means the picture is complete in the buffer.
    glFinish();
    ++frames_;
    return monotonic_us();
  }

  cv::Mat read_pixels() override {
    make_current();
    return picture_.read_pixels("offscreen display");
  }

  std::string describe() const override {
    std::ostringstream out;
    out << "offscreen " << width_ << "x" << height_ << " (" << platform_ << ", " << renderer_
        << ", " << frames_ << " frames presented)";
    return out.str();
  }

 private:
  void open() {
    std::string surfaceless_why;
    std::string default_why;
    display_ = open_surfaceless(surfaceless_why);
    platform_ = "EGL surfaceless";
    if (display_ == EGL_NO_DISPLAY) {
      display_ = open_default(default_why);
      platform_ = "EGL default display";
    }
    if (display_ == EGL_NO_DISPLAY) {
      throw Error("offscreen display: no EGL display: surfaceless platform: " + surfaceless_why +
                  "; default display: " + default_why);
    }
    if (eglBindAPI(EGL_OPENGL_ES_API) != EGL_TRUE) {
      throw Error("offscreen display: " + egl_failure("eglBindAPI(EGL_OPENGL_ES_API)"));
    }

    const bool surfaceless_context =
        has_extension(eglQueryString(display_, EGL_EXTENSIONS), "EGL_KHR_surfaceless_context");
    // eglChooseConfig defaults EGL_SURFACE_TYPE to windows, which a surfaceless platform
    // has none of; ask for pbuffer support, which both paths can give.
    const EGLint config_attributes[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE,
                                        EGL_OPENGL_ES3_BIT, EGL_NONE};
    EGLConfig config = nullptr;
    EGLint config_count = 0;
    if (eglChooseConfig(display_, config_attributes, &config, 1, &config_count) != EGL_TRUE) {
      throw Error("offscreen display: " + egl_failure("eglChooseConfig"));
    }
    if (config_count == 0) {
      throw Error("offscreen display: " + platform_ + " has no GL ES 3 config with pbuffers");
    }

    const EGLint context_attributes[] = {EGL_CONTEXT_CLIENT_VERSION, 3, EGL_NONE};
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, context_attributes);
    if (context_ == EGL_NO_CONTEXT) {
      throw Error("offscreen display: " + egl_failure("eglCreateContext(GL ES 3)"));
    }
    if (!surfaceless_context) {
      // The pbuffer is only something to make the context current on; drawing goes to
      // the framebuffer object either way, so both paths render identically.
      const EGLint pbuffer_attributes[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      surface_ = eglCreatePbufferSurface(display_, config, pbuffer_attributes);
      if (surface_ == EGL_NO_SURFACE) {
        throw Error("offscreen display: " + egl_failure("eglCreatePbufferSurface"));
      }
    }
    if (eglMakeCurrent(display_, surface_, surface_, context_) != EGL_TRUE) {
      throw Error("offscreen display: " + egl_failure("eglMakeCurrent"));
    }

    const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    renderer_ = std::string(renderer ? renderer : "unknown renderer") + ", " +
                (version ? version : "unknown version");
    picture_.create(width_, height_, "offscreen display", renderer_);
  }

  void close() noexcept {
    if (display_ == EGL_NO_DISPLAY) return;
    if (context_ != EGL_NO_CONTEXT &&
        eglMakeCurrent(display_, surface_, surface_, context_) == EGL_TRUE) {
      picture_.release();
    }
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
    if (surface_ != EGL_NO_SURFACE) eglDestroySurface(display_, surface_);
    release_egl_display(display_);
    display_ = EGL_NO_DISPLAY;
    context_ = EGL_NO_CONTEXT;
    surface_ = EGL_NO_SURFACE;
  }

  int width_;
  int height_;
  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  EGLSurface surface_ = EGL_NO_SURFACE;
  PictureBuffer picture_;
  std::string platform_;
  std::string renderer_;
  int64_t frames_ = 0;
};

}  // namespace

std::unique_ptr<Display> open_offscreen_display(int width, int height) {
  return std::make_unique<OffscreenDisplay>(width, height);
}

}  // namespace ostd::overlay
