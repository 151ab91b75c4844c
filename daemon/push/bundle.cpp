#include "daemon/push/bundle.hpp"

#include <archive.h>
#include <archive_entry.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <memory>

#include "daemon/common/error.hpp"

namespace ostd::push {
namespace {

namespace fs = std::filesystem;

struct ReadCloser {
  void operator()(archive* a) const { archive_read_free(a); }
};
struct WriteCloser {
  void operator()(archive* a) const { archive_write_free(a); }
};

std::string archive_problem(archive* a) {
  const char* s = archive_error_string(a);
  return s != nullptr ? s : "unknown archive error";
}

void add_file(archive* a, const fs::path& file, const std::string& name) {
  struct stat st {};
  if (lstat(file.c_str(), &st) != 0) throw Error(file.string() + ": " + std::strerror(errno));
  std::unique_ptr<archive_entry, decltype(&archive_entry_free)> entry(archive_entry_new(),
                                                                      archive_entry_free);
  archive_entry_set_pathname(entry.get(), name.c_str());
  archive_entry_set_mode(entry.get(), S_ISDIR(st.st_mode) ? (AE_IFDIR | 0755) : (AE_IFREG | 0644));
  archive_entry_set_size(entry.get(), S_ISDIR(st.st_mode) ? 0 : st.st_size);
  archive_entry_set_mtime(entry.get(), st.st_mtime, 0);
  if (archive_write_header(a, entry.get()) != ARCHIVE_OK)
    throw Error(file.string() + ": " + archive_problem(a));
  if (S_ISDIR(st.st_mode)) return;
  std::ifstream in(file, std::ios::binary);
  char buffer[65536];
  while (in.read(buffer, sizeof buffer) || in.gcount() > 0) {
    if (archive_write_data(a, buffer, static_cast<size_t>(in.gcount())) < 0)
      throw Error(file.string() + ": " + archive_problem(a));
  }
}

void check_kind(const fs::path& p) {
  const fs::file_status s = fs::symlink_status(p);
  if (fs::is_symlink(s))
    throw Error(p.string() + ": a symbolic link; push the file or folder it points to");
  if (!fs::is_regular_file(s) && !fs::is_directory(s))
    throw Error(p.string() + ": not a file or a folder");
}

// A path inside the bundle, as the box will take it; empty when it would escape.
std::string safe_name(const char* raw) {
  if (raw == nullptr || *raw == '\0' || raw[0] == '/') return {};
  fs::path normal = fs::path(raw).lexically_normal();
  std::string s = normal.string();
  while (!s.empty() && s.back() == '/') s.pop_back();
  if (s.empty() || s == "." || s.rfind("..", 0) == 0) return {};
  for (const auto& part : normal) {
    if (part == "..") return {};
  }
  return s;
}

}  // namespace

void write_bundle(int fd, const std::vector<fs::path>& items) {
  std::unique_ptr<archive, WriteCloser> a(archive_write_new());
  archive_write_set_format_pax_restricted(a.get());
  if (archive_write_open_fd(a.get(), fd) != ARCHIVE_OK)
    throw Error("bundle: " + archive_problem(a.get()));
  for (const fs::path& item : items) {
    if (!fs::exists(fs::symlink_status(item)))
      throw Error(item.string() + ": no such file or folder");
    check_kind(item);
    const std::string top = fs::absolute(item).lexically_normal().filename().string();
    if (top.empty()) throw Error(item.string() + ": give a file or a folder, not a root");
    add_file(a.get(), item, top);
    if (!fs::is_directory(item)) continue;
    for (auto it = fs::recursive_directory_iterator(item); it != fs::recursive_directory_iterator();
         ++it) {
      check_kind(it->path());
      add_file(a.get(), it->path(), top + "/" + fs::relative(it->path(), item).string());
    }
  }
  if (archive_write_close(a.get()) != ARCHIVE_OK)
    throw Error("bundle: " + archive_problem(a.get()));
}

void read_bundle(int fd, const fs::path& into, const BundleLimits& limits) {
  std::unique_ptr<archive, ReadCloser> a(archive_read_new());
  archive_read_support_format_all(a.get());
  archive_read_support_filter_all(a.get());
  if (archive_read_open_fd(a.get(), fd, 65536) != ARCHIVE_OK)
    throw Error("bundle: not an archive: " + archive_problem(a.get()));
  uint64_t bytes = 0;
  uint64_t entries = 0;
  archive_entry* entry = nullptr;
  for (;;) {
    const int r = archive_read_next_header(a.get(), &entry);
    if (r == ARCHIVE_EOF) break;
    if (r != ARCHIVE_OK) throw Error("bundle: " + archive_problem(a.get()));
    const char* raw = archive_entry_pathname(entry);
    const std::string shown = raw != nullptr ? raw : "(no name)";
    if (++entries > limits.max_entries)
      throw Error("bundle: more than " + std::to_string(limits.max_entries) + " entries");
    const std::string name = safe_name(raw);
    if (name.empty())
      throw Error("bundle: " + shown + ": a path outside the bundle (absolute or with ..)");
    const mode_t type = archive_entry_filetype(entry);
    if (type == AE_IFLNK || archive_entry_hardlink(entry) != nullptr)
      throw Error("bundle: " + shown + ": a link (only files and folders are taken)");
    if (type != AE_IFREG && type != AE_IFDIR)
      throw Error("bundle: " + shown +
                  ": not a file or a folder (only files and folders are taken)");
    const fs::path target = into / name;
    fs::create_directories(type == AE_IFDIR ? target : target.parent_path());
    if (type == AE_IFDIR) continue;
    const int64_t size = archive_entry_size(entry);
    bytes += static_cast<uint64_t>(size < 0 ? 0 : size);
    if (bytes > limits.max_bytes)
      throw Error("bundle: larger than " + std::to_string(limits.max_bytes >> 20) + " MiB (at " +
                  shown + ")");
    const int out =
        open(target.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0640);
    if (out < 0) throw Error("bundle: " + shown + ": " + std::strerror(errno) + " (given twice?)");
    const int copied = archive_read_data_into_fd(a.get(), out);
    const bool synced = fsync(out) == 0;
    close(out);
    if (copied != ARCHIVE_OK || !synced)
      throw Error("bundle: " + shown + ": " + archive_problem(a.get()));
  }
}

}  // namespace ostd::push
