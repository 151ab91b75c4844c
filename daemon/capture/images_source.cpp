#include <algorithm>
#include <cctype>
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <system_error>
#include <vector>

#include <jpeglib.h>
#include <opencv2/imgcodecs.hpp>

#include "daemon/capture/file_sources.hpp"
#include "daemon/common/bounded_file.hpp"
#include "daemon/common/clock.hpp"
#include "daemon/common/error.hpp"

namespace ostd::capture {

namespace fs = std::filesystem;

namespace {

uint32_t big_endian(const unsigned char* p, int bytes) {
  uint32_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  return v;
}

struct ImageSize {
  uint32_t width = 0, height = 0;
};

void check_size(const ImageSize& size, const std::string& where) {
  if (const std::string problem = frame_size_problem(size.width, size.height); !problem.empty()) {
    throw Error(where + ": an image of " + problem);
  }
}

std::string chunk_past_the_end(const std::string& where, const std::string& type, std::size_t at) {
  return where + ": PNG cut short: its " + type + " chunk at byte " + std::to_string(at) +
         " runs past the end of the file";
}

// PNG: the signature, then chunks (length, type, data, CRC) up to IEND, the first IHDR.
ImageSize walk_png(const unsigned char* d, std::size_t n, const std::string& where) {
  ImageSize size;
  std::size_t at = 8;
  for (bool first = true;; first = false) {
    if (n - at < 12) throw Error(where + ": PNG cut short: the file ends before its IEND chunk");
    const uint32_t length = big_endian(d + at, 4);
    const std::string type(reinterpret_cast<const char*>(d + at + 4), 4);
    if (length > n - at - 12) throw Error(chunk_past_the_end(where, type, at));
    if (first) {
      if (type != "IHDR" || length != 13) throw Error(where + ": PNG without an IHDR chunk first");
      size = {big_endian(d + at + 8, 4), big_endian(d + at + 12, 4)};
      check_size(size, where);
    }
    at += 12 + length;
    if (type == "IEND") return size;
  }
}

// JPEG: segments (marker, length, data) from SOI to EOI, the entropy-coded data after
// each SOS running to the next marker; the size is in the SOF segment.
ImageSize walk_jpeg(const unsigned char* d, std::size_t n, const std::string& where) {
  const std::string cut = where + ": JPEG cut short: the file ends before its end-of-image marker";
  ImageSize size;
  bool have_frame = false;
  std::size_t at = 2;
  for (;;) {
    if (n - at < 2) throw Error(cut);
    if (d[at] != 0xff) {
      throw Error(where + ": not a JPEG marker at byte " + std::to_string(at) + " (damaged file)");
    }
    const unsigned marker = d[at + 1];
    at += 2;
    if (marker == 0xff) {  // fill byte before a marker
      --at;
      continue;
    }
    if (marker == 0xd9) break;                                           // EOI
    if (marker == 0x01 || (marker >= 0xd0 && marker <= 0xd7)) continue;  // no length
    if (n - at < 2) throw Error(cut);
    const uint32_t length = big_endian(d + at, 2);
    if (length < 2 || length > n - at) throw Error(cut);
    const bool sof =
        marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
    if (sof) {
      if (length < 8) throw Error(where + ": JPEG frame header too short (damaged file)");
      size = {big_endian(d + at + 5, 2), big_endian(d + at + 3, 2)};
      check_size(size, where);
      have_frame = true;
    }
    at += length;
    if (marker == 0xda) {  // SOS: entropy-coded data up to the next marker
      if (!have_frame) throw Error(where + ": JPEG image data before its frame header");
      for (;;) {
        if (n - at < 2) throw Error(cut);
        if (d[at] == 0xff && d[at + 1] != 0x00 && !(d[at + 1] >= 0xd0 && d[at + 1] <= 0xd7)) break;
        ++at;
      }
    }
  }
  if (!have_frame) throw Error(where + ": JPEG without a frame header");
  return size;
}

// libjpeg's errors end the decode through a longjmp back to decode_jpeg (its error
// manager must not return), and its warnings are errors too: libjpeg calls corrupt
// entropy data ("bad Huffman code", "premature end of data segment") a warning and
// decodes a damaged picture as if it were a frame, which is what OpenCV's imdecode does.
struct JpegErrors {
  jpeg_error_mgr manager;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

extern "C" void on_jpeg_error(j_common_ptr info) {
  auto* errors = reinterpret_cast<JpegErrors*>(info->err);
  (*info->err->format_message)(info, errors->message);
  std::longjmp(errors->jump, 1);
}

extern "C" void on_jpeg_message(j_common_ptr info, int level) {
  if (level < 0) on_jpeg_error(info);  // a warning: the data is corrupt
}

// Grey, as OpenCV's IMREAD_GRAYSCALE decodes a JPEG (libjpeg's own YCbCr → Y). No object
// with a destructor is made between setjmp and the calls that may longjmp.
cv::Mat decode_jpeg(const unsigned char* d, std::size_t n, const ImageSize& size,
                    const std::string& where) {
  cv::Mat gray(static_cast<int>(size.height), static_cast<int>(size.width), CV_8UC1);
  jpeg_decompress_struct info{};
  JpegErrors errors{};
  info.err = jpeg_std_error(&errors.manager);
  errors.manager.error_exit = on_jpeg_error;
  errors.manager.emit_message = on_jpeg_message;
  if (setjmp(errors.jump) != 0) {
    jpeg_destroy_decompress(&info);
    throw Error(where + ": cannot decode: " + errors.message);
  }
  jpeg_create_decompress(&info);
  jpeg_mem_src(&info, d, static_cast<unsigned long>(n));
  jpeg_read_header(&info, TRUE);
  info.out_color_space = JCS_GRAYSCALE;
  jpeg_start_decompress(&info);
  const bool fits = info.output_width == size.width && info.output_height == size.height &&
                    info.output_components == 1;
  while (fits && info.output_scanline < info.output_height) {
    JSAMPROW row = gray.ptr(static_cast<int>(info.output_scanline));
    jpeg_read_scanlines(&info, &row, 1);
  }
  if (fits) jpeg_finish_decompress(&info);
  jpeg_destroy_decompress(&info);
  if (!fits) throw Error(where + ": JPEG frame header and image data disagree (damaged file)");
  return gray;
}

bool has_image_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

}  // namespace

std::string frame_size_problem(int64_t width, int64_t height) {
  const auto within = [](int64_t v) { return v >= kMinFrameSide && v <= kMaxFrameSide; };
  if (within(width) && within(height)) return "";
  const auto size = [](int64_t w, int64_t h) {
    return std::to_string(w) + "×" + std::to_string(h);
  };
  return size(width, height) + " pixels; a frame is " + size(kMinFrameSide, kMinFrameSide) +
         " to " + size(kMaxFrameSide, kMaxFrameSide);
}

cv::Mat decode_grey_image(std::string_view bytes, const std::string& where) {
  const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t n = bytes.size();
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n >= 3 && d[0] == 0xff && d[1] == 0xd8 && d[2] == 0xff) {
    return decode_jpeg(d, n, walk_jpeg(d, n, where), where);
  }
  if (n < 8 || !std::equal(kPng, kPng + 8, d)) {
    throw Error(where + ": not a PNG or JPEG image (its first bytes are neither's)");
  }
  const ImageSize size = walk_png(d, n, where);
  // libpng fails on damaged data by itself (CRC and zlib errors), so OpenCV's decoder,
  // which gives up on its errors, is enough for PNG.
  cv::Mat gray;
  try {
    const cv::Mat buffer(1, static_cast<int>(n), CV_8UC1, const_cast<unsigned char*>(d));
    gray = cv::imdecode(buffer, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw Error(where + ": cannot decode: " + e.err);
  }
  if (gray.empty()) throw Error(where + ": cannot decode (damaged image data)");
  if (gray.cols != static_cast<int>(size.width) || gray.rows != static_cast<int>(size.height)) {
    throw Error(where + ": decodes to " + std::to_string(gray.cols) + "×" +
                std::to_string(gray.rows) + " pixels, its header says " +
                std::to_string(size.width) + "×" + std::to_string(size.height));
  }
  return gray;
}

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
  try {
    f.gray = decode_grey_image(read_bounded_file(file, "image", kMaxImageBytes), file.string());
  } catch (const Error& e) {
    throw Error(uri_ + ": " + e.what());
  }
  f.t_capture_us = monotonic_us();
  f.sequence = sequence_++;
  ++index_;
  return f;
}

std::string ImagesSource::describe() const {
  return uri_ + " " + std::to_string(files_.size()) + " images" + (loop_ ? ", looping" : "");
}

}  // namespace ostd::capture
