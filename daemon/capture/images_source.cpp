#include <algorithm>
#include <cctype>
#include <system_error>

#include <opencv2/imgcodecs.hpp>

#include "daemon/capture/file_sources.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace fs = std::filesystem;

namespace {

bool has_image_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

}  // namespace

ImagesSource::ImagesSource(const std::string& uri, const fs::path& dir, bool loop)
    : uri_(uri), loop_(loop) {
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (ec || !fs::exists(st)) {
    const std::string why = ec ? ec.message() : "No such file or directory";
    throw Error(uri_ + ": cannot open directory: " + why);
  }
  if (!fs::is_directory(st)) throw Error(uri_ + ": " + dir.string() + " is not a directory");

  fs::directory_iterator it(dir, ec);
  if (ec) throw Error(uri_ + ": cannot list directory: " + ec.message());
  for (const fs::directory_entry& e : it) {
    // A directory called x.png is not an image; a symlink to an image file is.
    if (has_image_extension(e.path()) && e.is_regular_file(ec)) files_.push_back(e.path());
  }
  if (files_.empty()) {
    throw Error(uri_ + ": no image files in " + dir.string() +
                " (expected names ending in .png, .jpg or .jpeg)");
  }
  std::sort(files_.begin(), files_.end(),
            [](const fs::path& a, const fs::path& b) { return a.filename() < b.filename(); });
}

std::optional<Frame> ImagesSource::next() {
  if (index_ == files_.size()) {
    if (!loop_) return std::nullopt;
    index_ = 0;
  }
  const fs::path& file = files_[index_];
  Frame f;
  f.gray = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
  if (f.gray.empty()) throw Error(uri_ + ": cannot decode " + file.string());
  f.t_capture_us = monotonic_us();
  f.sequence = sequence_++;
  ++index_;
  return f;
}

std::string ImagesSource::describe() const {
  return uri_ + " " + std::to_string(files_.size()) + " images" + (loop_ ? ", looping" : "");
}

}  // namespace ostd::capture
