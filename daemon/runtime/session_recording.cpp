#include "daemon/runtime/session_recording.hpp"

#include <sys/statvfs.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdlib>
#include <ctime>

#include <opencv2/imgcodecs.hpp>

#include "daemon/common/error.hpp"

namespace ostd::runtime {

namespace fs = std::filesystem;

fs::path sessions_dir(const config::SessionConfig& session) {
  if (!session.dir.empty()) return session.dir;
  if (const char* state = std::getenv("STATE_DIRECTORY"); state != nullptr && *state != '\0') {
    // systemd may list several folders, ':'-separated; the first is the daemon's own.
    const std::string first = std::string(state).substr(0, std::string(state).find(':'));
    return fs::path(first) / "sessions";
  }
  return {};
}

std::string session_file_name(const std::string& utc_compact, const std::string& trainee) {
  std::string name;
  for (char ch : trainee) {
    const auto u = static_cast<unsigned char>(ch);
    if (std::isalnum(u) || ch == '-' || ch == '_')
      name += ch;
    else if (ch == ' ' && !name.empty() && name.back() != '_')
      name += '_';
  }
  if (name.size() > 40) name.resize(40);
  return utc_compact + (name.empty() ? "" : "-" + name) + ".sqlite";
}

std::vector<fs::path> prune_sessions(const fs::path& dir, uint64_t keep_bytes,
                                     uint64_t room_bytes) {
  struct Entry {
    fs::path file;
    uint64_t bytes;
  };
  std::vector<Entry> sessions;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file(ec) || e.path().extension() != ".sqlite") continue;
    uint64_t bytes = e.file_size(ec);
    for (const char* side : {"-wal", "-shm"}) {
      const fs::path p = e.path().string() + side;
      if (fs::exists(p, ec)) bytes += fs::file_size(p, ec);
    }
    sessions.push_back({e.path(), bytes});
  }
  // Named by their start time, so the name orders them.
  std::sort(sessions.begin(), sessions.end(),
            [](const Entry& a, const Entry& b) { return a.file < b.file; });
  uint64_t total = room_bytes;
  for (const Entry& e : sessions) total += e.bytes;
  std::vector<fs::path> removed;
  for (const Entry& e : sessions) {
    if (total <= keep_bytes) break;
    for (const char* side : {"", "-wal", "-shm"}) fs::remove(e.file.string() + side, ec);
    total -= std::min(total, e.bytes);
    removed.push_back(e.file);
  }
  return removed;
}

namespace {

std::string utc_compact_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::array<char, 32> text{};
  std::strftime(text.data(), text.size(), "%Y%m%dT%H%M%SZ", &tm);
  return text.data();
}

constexpr uint64_t kMiB = 1024 * 1024;
constexpr uint64_t kReserveBytes = 64 * kMiB;  // left to calibrations and pushes

}  // namespace

std::unique_ptr<SessionRecording> SessionRecording::start(const config::SessionConfig& config,
                                                          sessions::SessionInfo info,
                                                          std::ostream& log) {
  if (!config.record) return nullptr;
  const fs::path dir = sessions_dir(config);
  if (dir.empty()) {
    log << "ostd: session: not recorded (no session.dir, and no $STATE_DIRECTORY)" << std::endl;
    return nullptr;
  }
  try {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) throw Error(dir.string() + ": cannot make the sessions folder: " + ec.message());
    const uint64_t max_bytes = static_cast<uint64_t>(config.max_mb) * kMiB;
    for (const fs::path& old :
         prune_sessions(dir, static_cast<uint64_t>(config.keep_mb) * kMiB, max_bytes))
      log << "ostd: session: removed " << old.string()
          << " to stay within session.keep_mb = " << config.keep_mb << std::endl;
    struct statvfs fsinfo {};
    uint64_t cap = max_bytes;
    if (statvfs(dir.c_str(), &fsinfo) == 0) {
      const uint64_t free_bytes = static_cast<uint64_t>(fsinfo.f_bavail) * fsinfo.f_frsize;
      cap = std::min(cap, free_bytes > kReserveBytes ? free_bytes - kReserveBytes : 0);
    }
    if (cap < kMiB)
      throw Error(dir.string() +
                  ": less than 65 MB free; a session would take what "
                  "calibrations and pushes need");
    std::string trainee = config.trainee;
    for (const auto& [k, v] : info)
      if (k == sessions::kInfoTrainee) trainee = v;
    info.emplace_back(std::string(sessions::kInfoTrainee), trainee);
    sessions::WriterOptions options;
    options.max_bytes = cap;
    const fs::path file = dir / session_file_name(utc_compact_now(), trainee);
    auto writer = std::make_unique<sessions::SessionWriter>(file, info, options);
    log << "ostd: session: recording to " << file.string()
        << (trainee.empty() ? std::string() : " (trainee " + trainee + ")") << std::endl;
    return std::unique_ptr<SessionRecording>(
        new SessionRecording(std::move(writer), config.picture_every, log));
  } catch (const Error& e) {
    log << "ostd: session: not recorded: " << e.what() << std::endl;
  }
  return nullptr;
}

void SessionRecording::check() {
  if (stopped_logged_) return;
  const std::string why = writer_->problem();
  if (why.empty()) return;
  log_ << "ostd: session: " << why << "; the overlay goes on" << std::endl;
  stopped_logged_ = true;
}

void SessionRecording::frame(const sessions::FrameSample& sample, const cv::Mat& gray) {
  // The recording numbers its frames: the frame loop counts from 0 each time it starts
  // again with the same pipeline (a brightness set over the socket), the file never.
  sessions::FrameSample numbered = sample;
  numbered.frame = next_frame_++;
  writer_->add(numbered);
  if (picture_every_ > 0 && !gray.empty() &&
      numbered.frame % static_cast<uint64_t>(picture_every_) == 0) {
    // The frame loop only copies the picture; the writer's thread encodes it. Grey at
    // quality 75: the eye view needs the scene, not its fine texture.
    writer_->add_picture(numbered.frame, [picture = gray.clone()] {
      std::vector<unsigned char> jpeg;
      if (!cv::imencode(".jpg", picture, jpeg, {cv::IMWRITE_JPEG_QUALITY, 75})) jpeg.clear();
      return jpeg;
    });
  }
  check();
}

void SessionRecording::event(int64_t t_us, std::string kind, std::string detail) {
  writer_->add(sessions::SessionEvent{t_us, next_frame_, std::move(kind), std::move(detail)});
  check();
}

}  // namespace ostd::runtime
