// ostdctl against the running daemon on the simulated camera: status, brightness (seen in
// the overlay picture), reload of a good and a broken config, and requests that are not
// the protocol's, after which the daemon still answers.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon/sessions/session_file.hpp"
#include "tests/e2e/ostd_process.hpp"

namespace ostd::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
constexpr int kTimeoutS = 60;

struct Ctl {
  int status = -1;
  std::string out;
};

// Runs ostdctl, stdout and stderr together.
Ctl ostdctl(const fs::path& socket, const std::string& args) {
  const std::string command = std::string("timeout 30 ") + OSTDCTL_BINARY + " --socket " +
                              socket.string() + " " + args + " 2>&1";
  Ctl r;
  FILE* p = popen(command.c_str(), "r");
  char buffer[4096];
  std::size_t n = 0;
  while ((n = fread(buffer, 1, sizeof buffer, p)) > 0) r.out.append(buffer, n);
  const int s = pclose(p);
  r.status = WIFEXITED(s) ? WEXITSTATUS(s) : -1;
  return r;
}

json status_of(const fs::path& socket) {
  const Ctl r = ostdctl(socket, "--json status");
  EXPECT_EQ(r.status, 0) << r.out;
  return json::parse(r.out)["status"];
}

// Raw bytes to the socket, the reply as it came.
std::string raw_request(const fs::path& socket, const std::string& bytes) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::strncpy(a.sun_path, socket.c_str(), sizeof a.sun_path - 1);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return "connect failed";
  }
  (void)!write(fd, bytes.data(), bytes.size());
  shutdown(fd, SHUT_WR);
  std::string reply;
  char buffer[4096];
  ssize_t n = 0;
  while ((n = read(fd, buffer, sizeof buffer)) > 0)
    reply.append(buffer, static_cast<std::size_t>(n));
  close(fd);
  return reply;
}

int lit_pixels(const fs::path& png) {
  const cv::Mat picture = cv::imread(png.string(), cv::IMREAD_GRAYSCALE);
  return picture.empty() ? -1 : cv::countNonZero(picture);
}

template <class Pred>
bool eventually(Pred ok) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(kTimeoutS);
  while (std::chrono::steady_clock::now() < deadline) {
    if (ok()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

class ControlDaemon : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = make_temp_dir("control-daemon");
    const fs::path src = source_config_dir();
    std::string text = read_file(src / "ostd.toml");
    auto replace = [&](const std::string& from, const std::string& to) {
      const auto at = text.find(from);
      ASSERT_NE(at, std::string::npos) << from;
      text.replace(at, from.size(), to);
    };
    replace("\"calibration/paper-device.yaml\"",
            "\"" + (src / "calibration/paper-device.yaml").string() + "\"");
    replace("\"cases/example/case.toml\"",
            "\"" + (src / "cases/example/case.toml").string() + "\"");
    replace("path = \"xy-table\"", "path = \"static\"");
    replace("png_every = 0", "png_every = 3");
    replace("frames_per_step = 15", "frames_per_step = 1000000");  // the sweep would end
    config_text = text;
    config = dir / "ostd.toml";
    write_file(config, text);
    socket = dir / "control.sock";
    png = dir / "overlay.png";
    daemon = std::make_unique<BackgroundOstd>(
        std::vector<std::string>{"run", "--config", config.string(), "--control-socket",
                                 socket.string(), "--png", png.string()},
        dir / "stderr.txt");
    ASSERT_NE(daemon->wait_for_stderr(R"(ostd: [0-9.]+ fps \| tracking)", kTimeoutS),
              std::string::npos)
        << daemon->err();
  }
  void TearDown() override {
    if (daemon) {
      EXPECT_EQ(daemon->terminate(), 0) << daemon->err();
    }
    fs::remove_all(dir);
  }

  fs::path dir, config, socket, png;
  std::string config_text;
  std::unique_ptr<BackgroundOstd> daemon;
};

TEST_F(ControlDaemon, StatusTellsTrackingCalibrationAndConfig) {
  const json s = status_of(socket);
  EXPECT_EQ(s["tracking_state"], "tracking");
  EXPECT_GT(s["fps"].get<double>(), 0.0);
  EXPECT_GT(s["frames"].get<int>(), 0);
  EXPECT_GT(s["latency_p50_ms"].get<double>(), 0.0);
  EXPECT_EQ(s["brightness"], 1.0);
  EXPECT_EQ(s["config"], config.string());
  EXPECT_EQ(s["config_version"].get<std::string>().size(), 16u);
  EXPECT_EQ(s["calibration_method"], "paper-table-1");
  EXPECT_TRUE(s["last_errors"].empty()) << s.dump();
  // The person's form names the same fields.
  const Ctl text = ostdctl(socket, "status");
  EXPECT_EQ(text.status, 0);
  EXPECT_NE(text.out.find("tracking_state: tracking"), std::string::npos) << text.out;
}

TEST_F(ControlDaemon, BrightnessChangesTheOverlayPicture) {
  ASSERT_TRUE(eventually([&] { return lit_pixels(png) > 100; }));
  Ctl r = ostdctl(socket, "brightness 0");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(r.out, "brightness 0.0\n");
  // Black is transparent on the see-through display: nothing lit at brightness 0.
  EXPECT_TRUE(eventually([&] { return lit_pixels(png) == 0; }));
  r = ostdctl(socket, "brightness up");
  EXPECT_EQ(r.out, "brightness 0.1\n");
  EXPECT_TRUE(eventually([&] { return lit_pixels(png) > 100; }));
  EXPECT_DOUBLE_EQ(status_of(socket)["brightness"].get<double>(), 0.1);
  r = ostdctl(socket, "brightness down");
  EXPECT_EQ(r.out, "brightness 0.0\n");
  r = ostdctl(socket, "brightness 1.5");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("from 0 to 1, got 1.5"), std::string::npos) << r.out;
  r = ostdctl(socket, "brightness dim");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("expected up, down or a number"), std::string::npos) << r.out;
}

TEST_F(ControlDaemon, ReloadAppliesAGoodConfigAndRefusesABrokenOne) {
  const std::string version = status_of(socket)["config_version"];
  // The same config with another brightness: a new version, applied by the running process.
  std::string dimmer = config_text;
  dimmer.replace(dimmer.find("brightness = 1.0"), 16, "brightness = 0.5");
  write_file(config, dimmer);
  Ctl r = ostdctl(socket, "reload");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("reloaded"), std::string::npos) << r.out;
  json s = status_of(socket);
  EXPECT_NE(s["config_version"], version);
  EXPECT_DOUBLE_EQ(s["brightness"].get<double>(), 0.5);

  write_file(config, dimmer + "\n[display]\nbacklight = 3\n");
  r = ostdctl(socket, "reload");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("reload refused, keeping the running config"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(config.string()), std::string::npos) << "names the file: " << r.out;
  s = status_of(socket);
  EXPECT_DOUBLE_EQ(s["brightness"].get<double>(), 0.5);
  ASSERT_EQ(s["last_errors"].size(), 1u) << s.dump();
  EXPECT_NE(s["last_errors"][0].get<std::string>().find("refused"), std::string::npos);
  // Still drawing: the frame count goes on.
  const int frames = s["frames"];
  EXPECT_TRUE(eventually([&] { return status_of(socket)["frames"].get<int>() > frames; }));
}

TEST_F(ControlDaemon, ATraineeStartsTheirOwnSessionAndStaysAcrossAReload) {
  // Nothing is recorded yet (no session.dir, no $STATE_DIRECTORY): the name is kept, and
  // the reply says why there is no session.
  Ctl r = ostdctl(socket, "trainee Ida");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("trainee Ida noted, but not recorded"), std::string::npos) << r.out;
  EXPECT_EQ(status_of(socket)["trainee"], "Ida");

  // With a sessions folder, the reloaded config records for the trainee set over the socket.
  const fs::path sessions = dir / "sessions";
  std::string recorded = config_text;
  recorded.replace(recorded.find("dir = \"\""), 8, "dir = \"" + sessions.string() + "\"");
  write_file(config, recorded);
  r = ostdctl(socket, "reload");
  ASSERT_EQ(r.status, 0) << r.out;
  json s = status_of(socket);
  EXPECT_EQ(s["trainee"], "Ida");
  const std::string ida = s["session_file"];
  EXPECT_EQ(fs::path(ida).parent_path(), sessions);
  EXPECT_NE(ida.find("-Ida.sqlite"), std::string::npos) << ida;

  // The next trainee: Ida's session ends, complete; Ben's starts.
  const int frames = s["frames"];
  ASSERT_TRUE(eventually([&] { return status_of(socket)["frames"].get<int>() > frames + 10; }));
  r = ostdctl(socket, "trainee Ben");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("trainee Ben: recording to " + sessions.string()), std::string::npos)
      << r.out;
  s = status_of(socket);
  EXPECT_EQ(s["trainee"], "Ben");
  EXPECT_NE(s["session_file"].get<std::string>().find("-Ben.sqlite"), std::string::npos);
  const sessions::RecordedSession first = sessions::read_session(ida);
  EXPECT_EQ(first.info_value("trainee"), "Ida");
  EXPECT_GT(first.frames.size(), 10u);
  EXPECT_TRUE(first.info_value("ended_utc").has_value()) << "Ida's session was closed";

  r = ostdctl(socket, "trainee \"\"");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("printable characters"), std::string::npos) << r.out;
  EXPECT_EQ(status_of(socket)["trainee"], "Ben");
}

TEST_F(ControlDaemon, BadRequestsGetAnErrorAndTheDaemonGoesOn) {
  for (const std::string& bytes :
       {std::string("hello\n"), std::string("{\"cmd\":\"shutdown\"}\n"), std::string(8000, 'x'),
        std::string("\x00\x01\x02", 3), std::string()}) {
    const std::string reply = raw_request(socket, bytes);
    ASSERT_FALSE(reply.empty()) << "no reply to " << bytes.size() << " bytes";
    EXPECT_FALSE(json::parse(reply)["ok"]) << reply;
  }
  EXPECT_EQ(status_of(socket)["tracking_state"], "tracking");
  const Ctl r = ostdctl(socket, "recalibrate finish");
  EXPECT_EQ(r.status, 2) << "not an action: " << r.out;
}

// The green of the crosshair at a display pixel of the latest picture.
bool crosshair_at(const fs::path& png, int u, int v) {
  const cv::Mat picture = cv::imread(png.string(), cv::IMREAD_COLOR);
  if (picture.empty()) return false;
  const cv::Vec3b& bgr = picture.at<cv::Vec3b>(v, u);
  return bgr[1] > 200 && bgr[2] < 50 && bgr[0] < 50;
}

// The socket's side of the guided recalibration (the whole run with a wearer is
// tests/recalibration/test_recalibration_e2e.cpp): start, a confirmation taken with the
// marker in view, a second start refused, cancel, and the calibration in force untouched.
TEST_F(ControlDaemon, RecalibrateStartsConfirmsAndCancelsAndKeepsTheCalibration) {
  Ctl r = ostdctl(socket, "recalibrate confirm");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("no recalibration is running"), std::string::npos) << r.out;

  r = ostdctl(socket, "recalibrate");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("recalibration started"), std::string::npos) << r.out;
  EXPECT_TRUE(eventually(
      [&] { return status_of(socket)["recalibration"] == "target 1 of 8 at (54, 60)"; }));
  EXPECT_TRUE(eventually([&] { return crosshair_at(png, 54, 60); }))
      << "the first target's crosshair";

  r = ostdctl(socket, "recalibrate start");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("already running"), std::string::npos) << r.out;

  // The simulated marker stands still in view: the confirmation is taken.
  r = ostdctl(socket, "recalibrate confirm");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(eventually(
      [&] { return status_of(socket)["recalibration"] == "target 2 of 8 at (161, 60)"; }));
  EXPECT_TRUE(eventually([&] { return crosshair_at(png, 161, 60) && !crosshair_at(png, 54, 60); }));

  r = ostdctl(socket, "recalibrate cancel");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(eventually([&] { return status_of(socket)["recalibration"] == "idle"; }));
  const json s = status_of(socket);
  EXPECT_NE(s["recalibration_last"].get<std::string>().find(
                "cancelled by the control socket at target 2 of 8"),
            std::string::npos)
      << s.dump();
  EXPECT_EQ(s["calibration_method"], "paper-table-1") << "the calibration in force stays";
  EXPECT_NE(daemon->err().find("ostd: recalibration target 1 of 8 at (54, 60) confirmed by the "
                               "control socket"),
            std::string::npos)
      << daemon->err();
  EXPECT_TRUE(eventually([&] { return !crosshair_at(png, 161, 60); })) << "no crosshair after";
}

TEST(ControlClient, SaysSoWhenNoDaemonIsThere) {
  const Ctl r = ostdctl("/nonexistent/ostd.sock", "status");
  EXPECT_EQ(r.status, 3);
  EXPECT_NE(r.out.find("cannot connect to the daemon"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace ostd::test
