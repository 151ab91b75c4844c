#include "daemon/push/releases.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <vector>

#include "daemon/common/error.hpp"

namespace ostd::push {
namespace {

namespace fs = std::filesystem;

// UTC time to the microsecond: sorts as it was made, and two pushes never collide.
std::string release_id() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto us =
      std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() %
      1000000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[64];
  const size_t n = std::strftime(text, sizeof text, "%Y%m%dT%H%M%S", &tm);
  std::snprintf(text + n, sizeof text - n, ".%06lldZ", static_cast<long long>(us));
  return text;
}

void sync_dir(const fs::path& dir) {
  const int fd = open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    fsync(fd);
    close(fd);
  }
}

}  // namespace

Releases::Releases(fs::path dir) : dir_(std::move(dir)) {
  std::error_code ec;
  fs::create_directories(dir_ / "releases", ec);
  if (ec) throw Error(dir_.string() + ": cannot make the releases folder: " + ec.message());
}

fs::path Releases::current() const {
  std::error_code ec;
  fs::path target = fs::canonical(dir_ / "current", ec);
  if (ec) throw Error((dir_ / "current").string() + ": no current config: " + ec.message());
  return target;
}

std::optional<fs::path> Releases::previous() const {
  std::error_code ec;
  const fs::path target = fs::canonical(dir_ / "previous", ec);
  if (ec) return {};
  return target;
}

fs::path Releases::make_staging() const {
  fs::path staging = dir_ / ("staging-" + release_id());
  std::error_code ec;
  if (!fs::create_directory(staging, ec))
    throw Error(staging.string() + ": cannot make the staging folder: " +
                (ec ? ec.message() : std::string("it exists")));
  return staging;
}

void Releases::copy_current_into(const fs::path& staging) const {
  std::error_code ec;
  fs::copy(current(), staging, fs::copy_options::recursive | fs::copy_options::skip_symlinks, ec);
  if (ec) throw Error(staging.string() + ": cannot copy the current config: " + ec.message());
}

void Releases::point(const std::string& link, const fs::path& target) const {
  const fs::path tmp = dir_ / ("." + link + ".new");
  std::error_code ec;
  fs::remove(tmp, ec);
  fs::create_symlink(target, tmp, ec);
  if (!ec) fs::rename(tmp, dir_ / link, ec);
  if (ec) throw Error((dir_ / link).string() + ": cannot switch: " + ec.message());
  sync_dir(dir_);
}

fs::path Releases::commit(const fs::path& staging) {
  const fs::path was = current();
  fs::path release = dir_ / "releases" / staging.filename().string().substr(8);
  std::error_code ec;
  fs::rename(staging, release, ec);
  if (ec) throw Error(release.string() + ": cannot move the staged release: " + ec.message());
  sync_dir(dir_ / "releases");
  point("previous", was);
  point("current", release);
  return release;
}

void Releases::rollback() {
  const std::optional<fs::path> before = previous();
  if (!before) throw Error(dir_.string() + ": nothing to roll back to (no previous config)");
  const fs::path now = current();
  point("current", *before);
  point("previous", now);
}

void Releases::restore(const fs::path& was_current, const std::optional<fs::path>& was_previous) {
  point("current", was_current);
  if (was_previous) point("previous", *was_previous);
}

void Releases::prune(int keep) const {
  std::vector<fs::path> all;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir_ / "releases", ec)) all.push_back(e.path());
  std::sort(all.begin(), all.end());
  const fs::path cur = current();
  const std::optional<fs::path> prev = previous();
  const auto n = static_cast<std::ptrdiff_t>(all.size());
  for (std::ptrdiff_t i = 0; i < n - keep; ++i) {
    const fs::path p = fs::canonical(all[static_cast<size_t>(i)], ec);
    if (p == cur || (prev && p == *prev)) continue;
    fs::remove_all(all[static_cast<size_t>(i)], ec);
  }
  // A staging folder left by a push that was cut off.
  for (const auto& e : fs::directory_iterator(dir_, ec)) {
    if (e.path().filename().string().rfind("staging-", 0) == 0) fs::remove_all(e.path(), ec);
  }
}

}  // namespace ostd::push
