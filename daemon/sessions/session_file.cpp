#include "daemon/sessions/session_file.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <utility>
#include <variant>

#include <Eigen/Geometry>

#include "daemon/common/error.hpp"

namespace ostd::sessions {

std::string_view to_string(BodyState state) {
  switch (state) {
    case BodyState::kTracking:
      return "tracking";
    case BodyState::kLowConfidence:
      return "low-confidence";
    case BodyState::kLost:
      return "lost";
    case BodyState::kNoCamera:
      return "no-camera";
  }
  return "lost";
}

BodyState body_state_from_string(std::string_view text) {
  for (BodyState s :
       {BodyState::kTracking, BodyState::kLowConfidence, BodyState::kLost, BodyState::kNoCamera})
    if (to_string(s) == text) return s;
  throw Error("state \"" + std::string(text) +
              "\": expected tracking, low-confidence, lost or no-camera");
}

int64_t median_frame_interval_us(const RecordedSession& session) {
  std::vector<int64_t> dt;
  for (std::size_t i = 1; i < session.frames.size(); ++i)
    dt.push_back(session.frames[i].t_capture_us - session.frames[i - 1].t_capture_us);
  if (dt.empty()) return 0;
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  return std::max<int64_t>(0, dt[dt.size() / 2]);
}

std::optional<std::string> RecordedSession::info_value(std::string_view key) const {
  for (const auto& [k, v] : info)
    if (k == key) return v;
  return std::nullopt;
}

namespace {

constexpr const char* kSchema = R"sql(
CREATE TABLE info(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE frames(
  frame INTEGER PRIMARY KEY, t_capture_us INTEGER NOT NULL, t_present_us INTEGER,
  jaw_state TEXT NOT NULL,
  jaw_x REAL, jaw_y REAL, jaw_z REAL, jaw_qw REAL, jaw_qx REAL, jaw_qy REAL, jaw_qz REAL,
  drawn_x REAL, drawn_y REAL, drawn_z REAL,
  drawn_qw REAL, drawn_qx REAL, drawn_qy REAL, drawn_qz REAL,
  tool_state TEXT NOT NULL,
  tool_x REAL, tool_y REAL, tool_z REAL, tool_qw REAL, tool_qx REAL, tool_qy REAL, tool_qz REAL,
  tip_x REAL, tip_y REAL, tip_z REAL, axis_x REAL, axis_y REAL, axis_z REAL,
  entry_offset_mm REAL, angle_deg REAL, depth_remaining_mm REAL, nerve_mm REAL, alarm INTEGER,
  brightness REAL NOT NULL);
CREATE TABLE events(t_us INTEGER NOT NULL, frame INTEGER NOT NULL, kind TEXT NOT NULL,
                    detail TEXT NOT NULL);
CREATE TABLE pictures(frame INTEGER PRIMARY KEY, jpeg BLOB NOT NULL);
)sql";

// The frames table's columns, frame included, in the order insert and select use.
constexpr int kFrameColumns = 38;
std::string frame_insert() {
  std::string sql = "INSERT INTO frames VALUES(?";
  for (int i = 1; i < kFrameColumns; ++i) sql += ",?";
  return sql + ")";
}
constexpr const char* kFrameSelect =
    "SELECT frame, t_capture_us, t_present_us, jaw_state, jaw_x, jaw_y, jaw_z, jaw_qw, jaw_qx, "
    "jaw_qy, jaw_qz, drawn_x, drawn_y, drawn_z, drawn_qw, drawn_qx, drawn_qy, drawn_qz, "
    "tool_state, tool_x, tool_y, tool_z, tool_qw, tool_qx, tool_qy, tool_qz, tip_x, tip_y, tip_z, "
    "axis_x, axis_y, axis_z, entry_offset_mm, angle_deg, depth_remaining_mm, nerve_mm, alarm, "
    "brightness FROM frames ORDER BY frame";

std::string utc_now() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::array<char, 32> text{};
  std::strftime(text.data(), text.size(), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return text.data();
}

// An open database and the file's name for messages.
class Db {
 public:
  Db(const std::filesystem::path& file, int flags) : file_(file) {
    const int rc = sqlite3_open_v2(file.c_str(), &db_, flags, nullptr);
    if (rc != SQLITE_OK) {
      const std::string why = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
      sqlite3_close(db_);
      db_ = nullptr;
      throw Error(file.string() + ": cannot open the session file: " + why);
    }
    sqlite3_extended_result_codes(db_, 1);
  }
  ~Db() { sqlite3_close(db_); }
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;

  sqlite3* get() const { return db_; }
  const std::filesystem::path& file() const { return file_; }
  std::string error(std::string_view doing) const {
    return file_.string() + ": " + std::string(doing) + ": " + sqlite3_errmsg(db_);
  }
  void exec(const char* sql, std::string_view doing) const {
    if (sqlite3_exec(db_, sql, nullptr, nullptr, nullptr) != SQLITE_OK) throw Error(error(doing));
  }

 private:
  std::filesystem::path file_;
  sqlite3* db_ = nullptr;
};

class Statement {
 public:
  Statement(const Db& db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db.get(), sql, -1, &stmt_, nullptr) != SQLITE_OK)
      throw Error(db.error("not a session file of this format"));
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  sqlite3_stmt* get() const { return stmt_; }
  // Runs an insert; throws with SQLite's reason.
  void run(std::string_view doing) {
    const int rc = sqlite3_step(stmt_);
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
    if (rc != SQLITE_DONE) throw Error(db_.error(doing));
  }
  // Steps a select: true while there is a row.
  bool row(std::string_view doing) {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc != SQLITE_DONE) throw Error(db_.error(doing));
    return false;
  }

 private:
  const Db& db_;
  sqlite3_stmt* stmt_ = nullptr;
};

void bind_text(sqlite3_stmt* s, int i, std::string_view text) {
  sqlite3_bind_text(s, i, text.data(), static_cast<int>(text.size()), SQLITE_TRANSIENT);
}

// Binds seven columns from index i: translation, then quaternion w, x, y, z; NULLs
// without a pose.
void bind_pose(sqlite3_stmt* s, int i, const std::optional<Eigen::Matrix4d>& T) {
  if (!T) {
    for (int k = 0; k < 7; ++k) sqlite3_bind_null(s, i + k);
    return;
  }
  const Eigen::Quaterniond q(Eigen::Matrix3d(T->topLeftCorner<3, 3>()));
  const std::array<double, 7> v = {(*T)(0, 3), (*T)(1, 3), (*T)(2, 3), q.w(), q.x(), q.y(), q.z()};
  for (int k = 0; k < 7; ++k) sqlite3_bind_double(s, i + k, v[static_cast<std::size_t>(k)]);
}

void bind_vector(sqlite3_stmt* s, int i, const std::optional<Eigen::Vector3d>& v) {
  for (int k = 0; k < 3; ++k) {
    if (v)
      sqlite3_bind_double(s, i + k, (*v)(k));
    else
      sqlite3_bind_null(s, i + k);
  }
}

void bind_frame(sqlite3_stmt* s, const FrameSample& f) {
  sqlite3_bind_int64(s, 1, static_cast<sqlite3_int64>(f.frame));
  sqlite3_bind_int64(s, 2, f.t_capture_us);
  if (f.t_present_us != 0)
    sqlite3_bind_int64(s, 3, f.t_present_us);
  else
    sqlite3_bind_null(s, 3);
  bind_text(s, 4, to_string(f.jaw.state));
  bind_pose(s, 5, f.jaw.T_cam_body);
  bind_pose(s, 12, f.T_cam_case_drawn);
  bind_text(s, 19, to_string(f.tool.state));
  bind_pose(s, 20, f.tool.T_cam_body);
  bind_vector(s, 27, f.tip_case_mm);
  bind_vector(s, 30, f.axis_case);
  if (f.guidance) {
    // The figures are the tip's: none while it is not seen; the alarm is held then.
    const GuidanceSample& g = *f.guidance;
    if (f.tip_case_mm) {
      sqlite3_bind_double(s, 33, g.entry_offset_mm);
      sqlite3_bind_double(s, 34, g.angle_deg);
      sqlite3_bind_double(s, 35, g.depth_remaining_mm);
      sqlite3_bind_double(s, 36, g.nerve_mm);
    } else {
      for (int k = 33; k <= 36; ++k) sqlite3_bind_null(s, k);
    }
    sqlite3_bind_int(s, 37, g.alarm ? 1 : 0);
  } else {
    for (int k = 33; k <= 37; ++k) sqlite3_bind_null(s, k);
  }
  sqlite3_bind_double(s, 38, f.brightness);
}

struct Picture {
  uint64_t frame = 0;
  std::vector<unsigned char> jpeg;
  std::function<std::vector<unsigned char>()> encode;  // when set, makes `jpeg` first
};
struct InfoValue {
  std::string key, value;
};
using Item = std::variant<FrameSample, SessionEvent, Picture, InfoValue>;

}  // namespace

struct SessionWriter::Impl {
  Impl(const std::filesystem::path& file, const WriterOptions& o)
      : db(file, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX), options(o) {}

  // The writer thread's: writes `batch` in one transaction; throws on the disk's refusal.
  void write(std::vector<Item>& batch) {
    db.exec("BEGIN", "cannot write");
    try {
      for (Item& item : batch) {
        if (const auto* f = std::get_if<FrameSample>(&item)) {
          bind_frame(insert_frame->get(), *f);
          insert_frame->run("cannot write a frame");
        } else if (const auto* e = std::get_if<SessionEvent>(&item)) {
          sqlite3_stmt* s = insert_event->get();
          sqlite3_bind_int64(s, 1, e->t_us);
          sqlite3_bind_int64(s, 2, static_cast<sqlite3_int64>(e->frame));
          bind_text(s, 3, e->kind);
          bind_text(s, 4, e->detail);
          insert_event->run("cannot write an event");
        } else if (auto* p = std::get_if<Picture>(&item)) {
          if (p->encode) p->jpeg = p->encode();
          if (p->jpeg.empty()) continue;  // the encoder could not: no picture of this frame
          sqlite3_stmt* s = insert_picture->get();
          sqlite3_bind_int64(s, 1, static_cast<sqlite3_int64>(p->frame));
          sqlite3_bind_blob(s, 2, p->jpeg.data(), static_cast<int>(p->jpeg.size()), SQLITE_STATIC);
          insert_picture->run("cannot write a picture");
        } else if (const auto* v = std::get_if<InfoValue>(&item)) {
          sqlite3_stmt* s = insert_info->get();
          bind_text(s, 1, v->key);
          bind_text(s, 2, v->value);
          insert_info->run("cannot write the session's info");
        }
      }
      db.exec("COMMIT", "cannot write");
    } catch (const Error&) {
      sqlite3_exec(db.get(), "ROLLBACK", nullptr, nullptr, nullptr);
      throw;
    }
  }

  void run() {
    std::unique_lock lock(mutex);
    while (true) {
      wake.wait_for(lock, options.flush_interval,
                    [&] { return closing || flush_wanted || queue.size() >= kBatch; });
      if (!queue.empty() && problem.empty()) {
        std::vector<Item> batch(std::make_move_iterator(queue.begin()),
                                std::make_move_iterator(queue.end()));
        queue.clear();
        writing = true;
        lock.unlock();
        std::string failure;
        try {
          write(batch);
        } catch (const Error& e) {
          failure = e.what();
        }
        lock.lock();
        writing = false;
        if (!failure.empty() && problem.empty()) problem = failure + "; recording stopped";
      }
      if (queue.empty() || !problem.empty()) flush_wanted = false;
      written.notify_all();
      // Closing writes what was queued while the last batch was being written, too.
      if (closing && (queue.empty() || !problem.empty())) return;
    }
  }

  bool push(Item item) {
    bool full = false;
    {
      const std::lock_guard lock(mutex);
      if (!problem.empty()) return false;
      if (queue.size() >= options.max_queued) {
        problem = db.file().string() + ": " + std::to_string(queue.size()) +
                  " records waiting for the disk, which is too slow; recording stopped";
        queue.clear();
        return false;
      }
      queue.push_back(std::move(item));
      full = queue.size() >= kBatch;
    }
    if (full) wake.notify_one();
    return true;
  }

  static constexpr std::size_t kBatch = 256;
  Db db;
  WriterOptions options;
  std::unique_ptr<Statement> insert_frame, insert_event, insert_picture, insert_info;
  std::mutex mutex;
  std::condition_variable wake, written;
  std::deque<Item> queue;
  bool closing = false, flush_wanted = false;
  bool writing = false;  // a batch taken off the queue is being written
  std::string problem;
  std::thread thread;
};

SessionWriter::SessionWriter(const std::filesystem::path& file, const SessionInfo& info,
                             const WriterOptions& options) {
  std::error_code ec;
  if (std::filesystem::exists(file, ec))
    throw Error(file.string() + ": a session file of that name exists already");
  impl_ = std::make_unique<Impl>(file, options);
  Db& db = impl_->db;
  try {
    // WAL with synchronous=NORMAL: a commit is an append to the log, with no wait for
    // the card, and a power cut loses at most the commits since the last checkpoint's
    // sync, never the database.
    if (options.max_bytes > 0) {
      const uint64_t pages = std::max<uint64_t>(options.max_bytes / 4096, 16);
      db.exec(("PRAGMA page_size=4096; PRAGMA max_page_count=" + std::to_string(pages)).c_str(),
              "cannot set up the session file");
    }
    // WAL with synchronous=NORMAL: a commit is an append to the log, with no wait for
    // the card, and a power cut loses at most the commits since the last checkpoint's
    // sync, never the database.
    db.exec("PRAGMA journal_mode=WAL", "cannot set up the session file");
    db.exec("PRAGMA synchronous=NORMAL", "cannot set up the session file");
    db.exec(("PRAGMA application_id=" + std::to_string(kApplicationId)).c_str(),
            "cannot set up the session file");
    db.exec(("PRAGMA user_version=" + std::to_string(kFormatVersion)).c_str(),
            "cannot set up the session file");
    db.exec(kSchema, "cannot create the session's tables");
    impl_->insert_frame = std::make_unique<Statement>(db, frame_insert().c_str());
    impl_->insert_event = std::make_unique<Statement>(db, "INSERT INTO events VALUES(?,?,?,?)");
    impl_->insert_picture = std::make_unique<Statement>(db, "INSERT INTO pictures VALUES(?,?)");
    impl_->insert_info = std::make_unique<Statement>(db, "INSERT OR REPLACE INTO info VALUES(?,?)");
    std::vector<Item> first;
    first.emplace_back(InfoValue{std::string(kInfoStartedUtc), utc_now()});
    for (const auto& [k, v] : info) first.emplace_back(InfoValue{k, v});
    impl_->write(first);
  } catch (const Error&) {
    impl_.reset();
    std::filesystem::remove(file, ec);
    throw;
  }
  impl_->thread = std::thread([impl = impl_.get()] { impl->run(); });
}

SessionWriter::~SessionWriter() {
  if (!impl_) return;
  set_info(kInfoEndedUtc, utc_now());
  {
    const std::lock_guard lock(impl_->mutex);
    impl_->closing = true;
  }
  impl_->wake.notify_one();
  impl_->thread.join();
  if (!impl_->problem.empty()) {
    // What stopped the recording goes into the file when there is still room for it.
    sqlite3_stmt* s = impl_->insert_info->get();
    bind_text(s, 1, kInfoStopped);
    bind_text(s, 2, impl_->problem);
    sqlite3_step(s);
    sqlite3_reset(s);
  }
  impl_->insert_frame.reset();
  impl_->insert_event.reset();
  impl_->insert_picture.reset();
  impl_->insert_info.reset();
}

bool SessionWriter::add(const FrameSample& frame) {
  return impl_->push(frame);
}
bool SessionWriter::add(const SessionEvent& event) {
  return impl_->push(event);
}
bool SessionWriter::add_picture(uint64_t frame, std::vector<unsigned char> jpeg) {
  return impl_->push(Picture{frame, std::move(jpeg), {}});
}

bool SessionWriter::add_picture(uint64_t frame,
                                std::function<std::vector<unsigned char>()> encode) {
  return impl_->push(Picture{frame, {}, std::move(encode)});
}
bool SessionWriter::set_info(std::string_view key, std::string value) {
  return impl_->push(InfoValue{std::string(key), std::move(value)});
}

void SessionWriter::flush() {
  std::unique_lock lock(impl_->mutex);
  impl_->flush_wanted = true;
  impl_->wake.notify_one();
  impl_->written.wait(
      lock, [&] { return (impl_->queue.empty() && !impl_->writing) || !impl_->problem.empty(); });
}

std::string SessionWriter::problem() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->problem;
}

const std::filesystem::path& SessionWriter::file() const {
  return impl_->db.file();
}

namespace {

// Reads the pose in columns [i, i + 7); nullopt when NULL. Throws naming the frame and
// column when the quaternion is not a rotation.
std::optional<Eigen::Matrix4d> column_pose(sqlite3_stmt* s, int i, const Db& db, uint64_t frame) {
  if (sqlite3_column_type(s, i) == SQLITE_NULL) return std::nullopt;
  std::array<double, 7> v{};
  for (int k = 0; k < 7; ++k) {
    if (sqlite3_column_type(s, i + k) == SQLITE_NULL)
      throw Error(db.file().string() + ": frame " + std::to_string(frame) + ": column " +
                  sqlite3_column_name(s, i + k) + " is empty but the pose's others are not");
    v[static_cast<std::size_t>(k)] = sqlite3_column_double(s, i + k);
  }
  Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  const double norm = q.norm();
  if (!std::isfinite(norm) || std::abs(norm - 1.0) > 1e-6 || !std::isfinite(v[0]) ||
      !std::isfinite(v[1]) || !std::isfinite(v[2]))
    throw Error(db.file().string() + ": frame " + std::to_string(frame) + ": the pose in " +
                sqlite3_column_name(s, i) + ".." + sqlite3_column_name(s, i + 6) +
                " is not a translation and a unit quaternion");
  q.normalize();
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = q.toRotationMatrix();
  T.topRightCorner<3, 1>() << v[0], v[1], v[2];
  return T;
}

std::optional<Eigen::Vector3d> column_vector(sqlite3_stmt* s, int i) {
  if (sqlite3_column_type(s, i) == SQLITE_NULL) return std::nullopt;
  return Eigen::Vector3d(sqlite3_column_double(s, i), sqlite3_column_double(s, i + 1),
                         sqlite3_column_double(s, i + 2));
}

std::string column_text(sqlite3_stmt* s, int i) {
  const unsigned char* text = sqlite3_column_text(s, i);
  return text ? reinterpret_cast<const char*>(text) : "";
}

BodyState column_state(sqlite3_stmt* s, int i, const Db& db, uint64_t frame) {
  try {
    return body_state_from_string(column_text(s, i));
  } catch (const Error& e) {
    throw Error(db.file().string() + ": frame " + std::to_string(frame) + ": " +
                sqlite3_column_name(s, i) + ": " + e.what());
  }
}

int pragma_int(const Db& db, const char* sql) {
  Statement s(db, sql);
  return s.row("cannot read the file's header") ? sqlite3_column_int(s.get(), 0) : 0;
}

void open_checked(const Db& db) {
  if (pragma_int(db, "PRAGMA application_id") != kApplicationId)
    throw Error(db.file().string() +
                ": not an ostd session file (an SQLite database of another application)");
  const int version = pragma_int(db, "PRAGMA user_version");
  if (version > kFormatVersion)
    throw Error(db.file().string() + ": session format " + std::to_string(version) +
                ", newer than this ostd reads (" + std::to_string(kFormatVersion) + ")");
}

}  // namespace

RecordedSession read_session(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    throw Error(file.string() + ": no such session file");
  // Read-write without create: a log left by a power cut is then rolled into the file.
  const Db db(file, SQLITE_OPEN_READWRITE);
  {
    // sqlite3_open does not read the file; the first statement finds a non-database.
    char* message = nullptr;
    if (sqlite3_exec(db.get(), "SELECT count(*) FROM sqlite_schema", nullptr, nullptr, &message) !=
        SQLITE_OK) {
      const std::string why = message ? message : "unreadable";
      sqlite3_free(message);
      throw Error(file.string() + ": not a session file (" + why + ")");
    }
  }
  open_checked(db);
  RecordedSession session;
  session.file = file;
  {
    Statement s(db, "SELECT key, value FROM info ORDER BY key");
    while (s.row("cannot read the info table"))
      session.info.emplace_back(column_text(s.get(), 0), column_text(s.get(), 1));
  }
  {
    Statement s(db, kFrameSelect);
    sqlite3_stmt* st = s.get();
    static_assert(kFrameColumns == 38, "the select below reads 38 columns");
    while (s.row("cannot read the frames")) {
      FrameSample f;
      const sqlite3_int64 n = sqlite3_column_int64(st, 0);
      if (n < 0) throw Error(file.string() + ": a frame numbered " + std::to_string(n));
      f.frame = static_cast<uint64_t>(n);
      f.t_capture_us = sqlite3_column_int64(st, 1);
      f.t_present_us = sqlite3_column_int64(st, 2);
      f.jaw.state = column_state(st, 3, db, f.frame);
      f.jaw.T_cam_body = column_pose(st, 4, db, f.frame);
      f.T_cam_case_drawn = column_pose(st, 11, db, f.frame);
      f.tool.state = column_state(st, 18, db, f.frame);
      f.tool.T_cam_body = column_pose(st, 19, db, f.frame);
      f.tip_case_mm = column_vector(st, 26);
      f.axis_case = column_vector(st, 29);
      if (sqlite3_column_type(st, 36) != SQLITE_NULL) {
        GuidanceSample g;  // NULL figures (the tip not seen) read as 0
        g.entry_offset_mm = sqlite3_column_double(st, 32);
        g.angle_deg = sqlite3_column_double(st, 33);
        g.depth_remaining_mm = sqlite3_column_double(st, 34);
        g.nerve_mm = sqlite3_column_double(st, 35);
        g.alarm = sqlite3_column_int(st, 36) != 0;
        f.guidance = g;
      }
      f.brightness = sqlite3_column_double(st, 37);
      if (!(f.brightness >= 0 && f.brightness <= 1))
        throw Error(file.string() + ": frame " + std::to_string(f.frame) + ": brightness " +
                    std::to_string(f.brightness) + ", expected 0..1");
      session.frames.push_back(std::move(f));
    }
  }
  {
    Statement s(db, "SELECT t_us, frame, kind, detail FROM events ORDER BY t_us, rowid");
    while (s.row("cannot read the events")) {
      SessionEvent e;
      e.t_us = sqlite3_column_int64(s.get(), 0);
      e.frame = static_cast<uint64_t>(std::max<sqlite3_int64>(0, sqlite3_column_int64(s.get(), 1)));
      e.kind = column_text(s.get(), 2);
      e.detail = column_text(s.get(), 3);
      session.events.push_back(std::move(e));
    }
  }
  {
    Statement s(db, "SELECT frame FROM pictures ORDER BY frame");
    while (s.row("cannot read the pictures"))
      session.picture_frames.push_back(static_cast<uint64_t>(sqlite3_column_int64(s.get(), 0)));
  }
  return session;
}

std::vector<unsigned char> read_picture(const std::filesystem::path& file, uint64_t frame) {
  const Db db(file, SQLITE_OPEN_READONLY);
  open_checked(db);
  Statement s(db, "SELECT jpeg FROM pictures WHERE frame = ?");
  sqlite3_bind_int64(s.get(), 1, static_cast<sqlite3_int64>(frame));
  if (!s.row("cannot read a picture")) return {};
  const auto* data = static_cast<const unsigned char*>(sqlite3_column_blob(s.get(), 0));
  const int size = sqlite3_column_bytes(s.get(), 0);
  return data ? std::vector<unsigned char>(data, data + size) : std::vector<unsigned char>{};
}

}  // namespace ostd::sessions
