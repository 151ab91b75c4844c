// images: and video: replay recordings; these tests pin down the order, the skipping,
// the looping and the messages a user sees when a recording is broken.
#include <sys/stat.h>

#include <cstdlib>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "daemon/capture/file_sources.hpp"
#include "daemon/capture/frame_source.hpp"
#include "daemon/common/error.hpp"
#include "tests/capture/temp_dir.hpp"

namespace ostd::capture {
namespace {

using testing::TempDir;

void write_grey(const std::filesystem::path& p, int level, cv::Size size = {32, 24}) {
  ASSERT_TRUE(cv::imwrite(p.string(), cv::Mat(size, CV_8UC1, cv::Scalar(level))));
}

void write_text(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p) << text;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

double level(const Frame& f) {
  return cv::mean(f.gray)[0];
}

std::unique_ptr<FrameSource> open_uri(const std::string& uri, bool loop = false) {
  config::CameraConfig cam;
  cam.loop = loop;
  return open_source(uri, cam, config::SimConfig{}, config::TrackingConfig{});
}

TEST(ImagesSource, PlaysImagesInNameOrderSkippingOtherNames) {
  TempDir dir;
  write_grey(dir / "b.png", 20, {64, 48});
  write_grey(dir / "a.PNG", 10);
  write_grey(dir / "c.jpg", 30);
  write_grey(dir / "d.JPEG", 40);
  // A colour image comes out grey: pure red is 0.299 × 255 ≈ 76 in BGR→GRAY.
  ASSERT_TRUE(
      cv::imwrite((dir / "e.png").string(), cv::Mat(24, 32, CV_8UC3, cv::Scalar(0, 0, 255))));
  write_text(dir / "notes.txt", "not an image");
  write_text(dir / "README", "not an image");
  std::filesystem::create_directory(dir / "f.png");  // a directory, not an image
  write_grey(dir / "g.bmp", 99);                     // decodable, but not a PNG or JPEG name

  auto src = open_uri("images:" + dir.path().string());
  EXPECT_FALSE(src->is_live());
  EXPECT_NE(src->describe().find("5 images"), std::string::npos) << src->describe();
  const std::vector<double> expected{10, 20, 30, 40, 76};
  for (size_t i = 0; i < expected.size(); ++i) {
    auto f = src->next();
    ASSERT_TRUE(f.has_value()) << "frame " << i;
    EXPECT_EQ(f->gray.type(), CV_8UC1);
    EXPECT_EQ(f->sequence, i);
    EXPECT_NEAR(level(*f), expected[i], 2.0) << "frame " << i;  // JPEG may be off by a level
    EXPECT_FALSE(f->T_cam_marker_truth.has_value());
    // Recorded sizes are kept, not scaled to camera.width × height: b.png is larger.
    EXPECT_EQ(f->gray.size(), i == 1 ? cv::Size(64, 48) : cv::Size(32, 24));
  }
  EXPECT_FALSE(src->next().has_value());
}

TEST(ImagesSource, LoopStartsAgainAtFirstImage) {
  TempDir dir;
  write_grey(dir / "001.png", 50);
  write_grey(dir / "002.png", 60);
  write_grey(dir / "003.png", 70);
  auto src = open_uri("images:" + dir.path().string(), /*loop=*/true);
  for (int i = 0; i < 7; ++i) {
    auto f = src->next();
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(level(*f), 50.0 + 10 * (i % 3)) << "frame " << i;
    EXPECT_EQ(f->sequence, static_cast<uint64_t>(i));
  }
}

TEST(ImagesSource, UndecodableImageIsErrorNamingTheFile) {
  TempDir dir;
  write_grey(dir / "001.png", 50);
  write_grey(dir / "002.png", 60);
  write_text(dir / "003.png", "this is not a PNG");
  const std::string uri = "images:" + dir.path().string();
  auto src = open_uri(uri);
  ASSERT_TRUE(src->next());
  ASSERT_TRUE(src->next());
  EXPECT_EQ(error_of([&] { src->next(); }),
            uri + ": " + (dir / "003.png").string() +
                ": not a PNG or JPEG image (its first bytes are neither's)");
}

TEST(ImagesSource, MissingDirectoryIsError) {
  TempDir dir;
  const std::string uri = "images:" + (dir / "nothing-here").string();
  EXPECT_EQ(error_of([&] { open_uri(uri); }),
            uri + ": cannot open directory: No such file or directory");
}

TEST(ImagesSource, DirectoryWithoutImagesIsError) {
  TempDir dir;
  write_text(dir / "notes.txt", "no images");
  const std::string uri = "images:" + dir.path().string();
  const std::string msg = error_of([&] { open_uri(uri); });
  EXPECT_EQ(msg.rfind(uri + ": no image files in ", 0), 0u) << msg;
  EXPECT_NE(msg.find(".png, .jpg or .jpeg"), std::string::npos) << msg;
}

TEST(ImagesSource, FileInsteadOfDirectoryIsError) {
  TempDir dir;
  write_grey(dir / "one.png", 1);
  const std::string uri = "images:" + (dir / "one.png").string();
  EXPECT_NE(error_of([&] { open_uri(uri); }).find("is not a directory"), std::string::npos);
}

// Frames whose grey level encodes their index, so order can be read back through MJPEG.
void write_video(const std::filesystem::path& p, int frames) {
  cv::VideoWriter w(p.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, cv::Size(64, 48),
                    /*isColor=*/true);
  ASSERT_TRUE(w.isOpened());
  for (int i = 0; i < frames; ++i) {
    w.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(20 + 15 * i)));
  }
}

TEST(VideoSource, ReadsBackEveryFrameOfAnMjpgAviInOrder) {
  TempDir dir;
  write_video(dir / "clip.avi", 12);
  auto src = open_uri("video:" + (dir / "clip.avi").string());
  EXPECT_FALSE(src->is_live());
  EXPECT_NE(src->describe().find("64x48"), std::string::npos) << src->describe();
  int n = 0;
  while (auto f = src->next()) {
    EXPECT_EQ(f->gray.type(), CV_8UC1);
    EXPECT_EQ(f->gray.size(), cv::Size(64, 48));
    EXPECT_NEAR(level(*f), 20 + 15 * n, 3.0) << "frame " << n;
    EXPECT_EQ(f->sequence, static_cast<uint64_t>(n));
    ++n;
  }
  EXPECT_EQ(n, 12);
}

TEST(VideoSource, LoopStartsAgainAtFirstFrame) {
  TempDir dir;
  write_video(dir / "clip.avi", 5);
  auto src = open_uri("video:" + (dir / "clip.avi").string(), /*loop=*/true);
  for (int i = 0; i < 13; ++i) {
    auto f = src->next();
    ASSERT_TRUE(f.has_value()) << "frame " << i;
    EXPECT_NEAR(level(*f), 20 + 15 * (i % 5), 3.0) << "frame " << i;
  }
}

TEST(VideoSource, MissingFileIsError) {
  TempDir dir;
  const std::string uri = "video:" + (dir / "none.avi").string();
  EXPECT_EQ(error_of([&] { open_uri(uri); }),
            uri + ": cannot read video: No such file or directory");
}

TEST(VideoSource, UndecodableFileIsErrorNamingIt) {
  TempDir dir;
  write_text(dir / "junk.avi", "this is not a video, only text pretending to be one");
  const std::string uri = "video:" + (dir / "junk.avi").string();
  const std::string msg = error_of([&] { open_uri(uri); });
  EXPECT_EQ(msg.rfind(uri + ": ", 0), 0u) << msg;
  // The file is named again after the prefix, in the sentence that says what went wrong.
  EXPECT_NE(msg.find((dir / "junk.avi").string(), uri.size()), std::string::npos) << msg;
  EXPECT_TRUE(msg.find("cannot decode") != std::string::npos ||
              msg.find("no decodable frame") != std::string::npos)
      << msg;
}

// ---- input hardening: damaged recordings are refused by name, never played ------------

std::string encoded(const std::string& ext, const cv::Mat& image) {
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(ext, image, bytes));
  return std::string(bytes.begin(), bytes.end());
}

cv::Mat gradient(cv::Size size) {
  cv::Mat m(size, CV_8UC1);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) m.at<uchar>(y, x) = static_cast<uchar>((x * 7 + y * 3) % 256);
  return m;
}

std::string error_of_decoding(const std::string& bytes) {
  return error_of([&] { decode_grey_image(bytes, "frame.img"); });
}

TEST(DecodeGreyImage, DecodesPngAndJpegAtTheirSize) {
  for (const char* ext : {".png", ".jpg"}) {
    const cv::Mat image = decode_grey_image(encoded(ext, gradient({64, 48})), "frame");
    EXPECT_EQ(image.size(), cv::Size(64, 48)) << ext;
    EXPECT_EQ(image.type(), CV_8UC1) << ext;
  }
}

// libjpeg decoded a JPEG cut to 10 % of itself as a frame, without a word.
TEST(DecodeGreyImage, EveryCutOfAJpegOrPngIsRefused) {
  for (const char* ext : {".jpg", ".png"}) {
    const std::string whole = encoded(ext, gradient({64, 48}));
    for (const std::size_t n : {whole.size() / 10, whole.size() / 2, whole.size() - 1}) {
      const std::string message = error_of_decoding(whole.substr(0, n));
      EXPECT_EQ(message.rfind("frame.img: ", 0), 0u) << message;
      EXPECT_NE(message.find("cut short"), std::string::npos)
          << ext << " cut to " << n << " of " << whole.size() << ": " << message;
    }
  }
}

TEST(DecodeGreyImage, TinyAndHugeImagesAreRefusedBeforeDecoding) {
  EXPECT_EQ(error_of_decoding(encoded(".png", cv::Mat(1, 1, CV_8UC1, cv::Scalar(9)))),
            "frame.img: an image of 1×1 pixels; a frame is 16×16 to 8192×8192");
  EXPECT_EQ(error_of_decoding(encoded(".jpg", cv::Mat(8, 300, CV_8UC1, cv::Scalar(9)))),
            "frame.img: an image of 300×8 pixels; a frame is 16×16 to 8192×8192");
  // A PNG header claiming 60000×60000: OpenCV printed its raw assertion text.
  std::string huge = encoded(".png", gradient({32, 24}));
  const unsigned char side[4] = {0x00, 0x00, 0xea, 0x60};  // 60000, big-endian
  huge.replace(16, 4, reinterpret_cast<const char*>(side), 4);
  huge.replace(20, 4, reinterpret_cast<const char*>(side), 4);
  EXPECT_EQ(error_of_decoding(huge),
            "frame.img: an image of 60000×60000 pixels; a frame is 16×16 to 8192×8192");
}

TEST(DecodeGreyImage, DamagedImageDataIsRefused) {
  std::string png = encoded(".png", gradient({64, 48}));
  png[png.find("IDAT") + 10] ^= 0x55;  // the chunk's CRC no longer matches
  EXPECT_EQ(error_of_decoding(png), "frame.img: cannot decode (damaged image data)");
  EXPECT_EQ(error_of_decoding(""),
            "frame.img: not a PNG or JPEG image (its first bytes are neither's)");
}

TEST(ImagesSource, ACutShortJpegInARecordingIsRefusedByName) {
  TempDir dir;
  write_grey(dir / "001.png", 50);
  const std::string whole = encoded(".jpg", gradient({64, 48}));
  write_text(dir / "002.jpg", whole.substr(0, whole.size() / 10));
  const std::string uri = "images:" + dir.path().string();
  auto src = open_uri(uri);
  ASSERT_TRUE(src->next());
  EXPECT_EQ(error_of([&] { src->next(); }),
            uri + ": " + (dir / "002.jpg").string() +
                ": JPEG cut short: the file ends before its end-of-image marker");
}

// A copy that failed part way: never played as if it were the whole recording. A cut
// that loses only the AVI's index at the end still holds every frame; one that leaves the
// first frames readable is refused when the end comes early; one that leaves FFmpeg
// nothing to start from is refused when it is opened.
TEST(VideoSource, AVideoCutShortIsRefusedNeverPlayedShort) {
  TempDir dir;
  write_video(dir / "clip.avi", 12);
  std::ifstream in(dir / "clip.avi", std::ios::binary);
  const std::string whole((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  int refused_at_the_end = 0;
  for (const std::size_t n : {whole.size() - 3, whole.size() * 9 / 10, whole.size() * 4 / 5,
                              whole.size() * 2 / 3, whole.size() / 2}) {
    write_text(dir / "cut.avi", whole.substr(0, n));
    const std::string uri = "video:" + (dir / "cut.avi").string();
    int frames = 0;
    const std::string message = error_of([&] {
      auto src = open_uri(uri);
      while (src->next()) ++frames;
    });
    if (message == "no error") {
      EXPECT_EQ(frames, 12) << "cut to " << n << " of " << whole.size() << " played short";
      continue;
    }
    EXPECT_EQ(message.rfind(uri + ": ", 0), 0u) << "cut to " << n << ": " << message;
    if (message.find(" ends after ") != std::string::npos) {
      ++refused_at_the_end;
      EXPECT_EQ(message, uri + ": " + (dir / "cut.avi").string() + " ends after " +
                             std::to_string(frames) +
                             " of the 12 frames its container states (cut short?)");
    } else {
      EXPECT_TRUE(message.find("no decodable frame") != std::string::npos ||
                  message.find("cannot decode") != std::string::npos)
          << message;
    }
  }
  EXPECT_GT(refused_at_the_end, 0);
}

TEST(VideoSource, AFifoOrATinyVideoIsRefused) {
  TempDir dir;
  ASSERT_EQ(::mkfifo((dir / "fifo.avi").c_str(), 0600), 0);
  EXPECT_EQ(
      error_of([&] { open_uri("video:" + (dir / "fifo.avi").string()); }),
      "video:" + (dir / "fifo.avi").string() + ": cannot read video: not a regular file (a FIFO)");
  cv::VideoWriter w((dir / "tiny.avi").string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0,
                    cv::Size(8, 8), true);
  ASSERT_TRUE(w.isOpened());
  w.write(cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(90)));
  w.release();
  EXPECT_EQ(error_of([&] { open_uri("video:" + (dir / "tiny.avi").string()); }),
            "video:" + (dir / "tiny.avi").string() +
                ": frames of 8×8 pixels; a frame is 16×16 to 8192×8192");
}

}  // namespace
}  // namespace ostd::capture
