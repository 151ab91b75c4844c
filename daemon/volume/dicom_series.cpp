#include "daemon/volume/dicom_series.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <sstream>
#include <system_error>

#include <gdcmImage.h>
#include <gdcmImageHelper.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmStringFilter.h>
#include <gdcmTag.h>
#include <gdcmTrace.h>

#include "daemon/common/error.hpp"

namespace ostd::volume {
namespace {

namespace fs = std::filesystem;

// A DICOM file of a CT slice is well under a megabyte; a file beyond this is not one.
constexpr std::uintmax_t kMaxFileBytes = std::uintmax_t{64} << 20;
// Slices further apart sideways than this, per millimetre along the normal, were taken
// with a tilted gantry (tan 0.5°).
constexpr double kMaxShear = 0.0087;

const gdcm::Tag kPixelData(0x7fe0, 0x0010);
const gdcm::Tag kSeriesUid(0x0020, 0x000e);
const gdcm::Tag kSopUid(0x0008, 0x0018);
const gdcm::Tag kModality(0x0008, 0x0060);
const gdcm::Tag kSeriesDescription(0x0008, 0x103e);
const gdcm::Tag kImagePosition(0x0020, 0x0032);
const gdcm::Tag kImageOrientation(0x0020, 0x0037);
const gdcm::Tag kSliceThickness(0x0018, 0x0050);

struct Slice {
  fs::path file;
  std::string series, sop, modality, description;
  unsigned cols = 0, rows = 0, frames = 1;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d row_dir = Eigen::Vector3d::UnitX();  // along a row: increasing column
  Eigen::Vector3d col_dir = Eigen::Vector3d::UnitY();  // down a column: increasing row
  double spacing_x = 1, spacing_y = 1, thickness = 0;
  bool has_geometry = false;
  double along = 0;  // position along the slice normal
};

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  while (!s.empty() && s.front() == ' ') s.erase(s.begin());
  return s;
}

// GDCM writes its warnings about odd files to stderr, which is the daemon's journal: they
// go to a stream of this module's instead, and what matters of them reaches the user as
// this module's errors. Reading runs on one thread, as GDCM's trace streams are global.
std::ostringstream& gdcm_warnings() {
  static std::ostringstream warnings;
  static const bool once = [] {
    gdcm::Trace::SetWarningStream(warnings);
    gdcm::Trace::SetDebugStream(warnings);
    gdcm::Trace::SetErrorStream(warnings);
    gdcm::Trace::DebugOff();
    gdcm::Trace::WarningOn();
    return true;
  }();
  (void)once;
  return warnings;
}

// The header of `file` (everything before the pixel data), or nothing when it is not
// DICOM.
std::optional<Slice> read_header(const fs::path& file) {
  gdcm_warnings().str("");
  gdcm::Reader reader;
  reader.SetFileName(file.c_str());
  if (!reader.ReadUpToTag(kPixelData)) return std::nullopt;
  const gdcm::File& f = reader.GetFile();
  const gdcm::DataSet& ds = f.GetDataSet();
  gdcm::StringFilter strings;
  strings.SetFile(f);
  Slice s;
  s.file = file;
  s.series = trimmed(strings.ToString(kSeriesUid));
  s.sop = trimmed(strings.ToString(kSopUid));
  s.modality = trimmed(strings.ToString(kModality));
  s.description = trimmed(strings.ToString(kSeriesDescription));
  const std::vector<unsigned> dims = gdcm::ImageHelper::GetDimensionsValue(f);
  if (dims.size() >= 2) {
    s.cols = dims[0];
    s.rows = dims[1];
  }
  if (dims.size() >= 3) s.frames = dims[2];
  s.has_geometry = ds.FindDataElement(kImagePosition) && ds.FindDataElement(kImageOrientation);
  const std::vector<double> origin = gdcm::ImageHelper::GetOriginValue(f);
  const std::vector<double> cosines = gdcm::ImageHelper::GetDirectionCosinesValue(f);
  const std::vector<double> spacing = gdcm::ImageHelper::GetSpacingValue(f);
  if (origin.size() >= 3) s.position = Eigen::Vector3d(origin[0], origin[1], origin[2]);
  if (cosines.size() >= 6) {
    s.row_dir = Eigen::Vector3d(cosines[0], cosines[1], cosines[2]);
    s.col_dir = Eigen::Vector3d(cosines[3], cosines[4], cosines[5]);
  }
  if (spacing.size() >= 2) {
    s.spacing_x = spacing[0];
    s.spacing_y = spacing[1];
  }
  const std::string thickness = trimmed(strings.ToString(kSliceThickness));
  if (!thickness.empty()) s.thickness = std::strtod(thickness.c_str(), nullptr);
  return s;
}

std::vector<Slice> scan(const fs::path& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) {
    throw Error(folder.string() + ": not a folder of DICOM files");
  }
  std::vector<fs::path> files;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    if (it->is_regular_file(ec) && it->file_size(ec) <= kMaxFileBytes) files.push_back(it->path());
  }
  if (ec) throw Error(folder.string() + ": cannot list: " + ec.message());
  std::sort(files.begin(), files.end());
  std::vector<Slice> slices;
  for (const fs::path& file : files) {
    if (std::optional<Slice> s = read_header(file)) slices.push_back(*s);
  }
  return slices;
}

std::string mm(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f mm", v);
  return buf;
}

// Reads the pixels of one slice into `out` (cols × rows floats), rescaled.
void decode(const Slice& s, float* out) {
  std::ostringstream& warnings = gdcm_warnings();
  warnings.str("");
  gdcm::ImageReader reader;
  reader.SetFileName(s.file.c_str());
  const bool read = reader.Read();
  // GDCM accepts pixel data that ends early ("Incomplete Pixel Data found, use file at own
  // risk"): the file was cut short, and what is missing would be read as zeros.
  if (read && warnings.str().find("Incomplete Pixel Data") != std::string::npos) {
    throw Error(s.file.string() + ": its pixel data ends early (truncated)");
  }
  if (!read) {
    throw Error(s.file.string() +
                ": cannot be decoded as a DICOM image (truncated, or not an image)");
  }
  const gdcm::Image& image = reader.GetImage();
  const gdcm::PixelFormat& format = image.GetPixelFormat();
  const std::size_t n = static_cast<std::size_t>(s.cols) * s.rows;
  if (format.GetSamplesPerPixel() != 1) {
    throw Error(s.file.string() + ": " + std::to_string(format.GetSamplesPerPixel()) +
                " samples per pixel; a scan slice has 1 (grey)");
  }
  std::vector<char> buffer(image.GetBufferLength());
  if (buffer.size() < n * format.GetPixelSize() || !image.GetBuffer(buffer.data())) {
    throw Error(s.file.string() + ": its pixel data is shorter than " + std::to_string(s.cols) +
                "x" + std::to_string(s.rows) + " pixels (truncated?)");
  }
  const double slope = image.GetSlope(), intercept = image.GetIntercept();
  const auto convert = [&](auto type_tag) {
    using T = decltype(type_tag);
    for (std::size_t i = 0; i < n; ++i) {
      T v;
      std::memcpy(&v, buffer.data() + i * sizeof(T), sizeof(T));
      out[i] = static_cast<float>(static_cast<double>(v) * slope + intercept);
    }
  };
  switch (format.GetScalarType()) {
    case gdcm::PixelFormat::INT8:
      convert(int8_t{});
      break;
    case gdcm::PixelFormat::UINT8:
      convert(uint8_t{});
      break;
    case gdcm::PixelFormat::INT16:
      convert(int16_t{});
      break;
    case gdcm::PixelFormat::UINT16:
      convert(uint16_t{});
      break;
    case gdcm::PixelFormat::INT32:
      convert(int32_t{});
      break;
    case gdcm::PixelFormat::UINT32:
      convert(uint32_t{});
      break;
    default:
      throw Error(s.file.string() + ": pixel type " + format.GetScalarTypeAsString() +
                  " is not one a scan is stored in");
  }
}

}  // namespace

Eigen::Vector3d Volume::spacing_mm() const {
  return Eigen::Vector3d(T_patient_voxel.block<3, 1>(0, 0).norm(),
                         T_patient_voxel.block<3, 1>(0, 1).norm(),
                         T_patient_voxel.block<3, 1>(0, 2).norm());
}

std::vector<SeriesInfo> list_dicom_series(const fs::path& folder) {
  std::map<std::string, SeriesInfo> series;
  for (const Slice& s : scan(folder)) {
    SeriesInfo& info = series[s.series];
    info.uid = s.series;
    info.description = s.description;
    info.modality = s.modality;
    ++info.slices;
  }
  std::vector<SeriesInfo> out;
  for (auto& [uid, info] : series) out.push_back(info);
  return out;
}

Volume read_dicom_series(const fs::path& folder, const std::string& series_uid,
                         const ReadLimits& limits) {
  std::vector<Slice> all = scan(folder);
  if (all.empty()) throw Error(folder.string() + ": no DICOM files in this folder");
  std::map<std::string, std::vector<Slice>> by_series;
  for (Slice& s : all) by_series[s.series].push_back(std::move(s));
  std::vector<Slice> slices;
  if (series_uid.empty()) {
    if (by_series.size() > 1) {
      std::string list;
      for (const auto& [uid, members] : by_series) {
        list += "\n  " + uid + " (" + members.front().modality + ", " +
                std::to_string(members.size()) + " files, \"" + members.front().description + "\")";
      }
      throw Error(folder.string() + ": holds " + std::to_string(by_series.size()) +
                  " series; name the one to use:" + list);
    }
    slices = std::move(by_series.begin()->second);
  } else {
    const auto it = by_series.find(series_uid);
    if (it == by_series.end()) {
      throw Error(folder.string() + ": no series " + series_uid + " in this folder");
    }
    slices = std::move(it->second);
  }

  const Slice& first = slices.front();
  if (first.frames > 1) {
    throw Error(first.file.string() + ": a multi-frame file (" + std::to_string(first.frames) +
                " frames); export the series as one file per slice");
  }
  if (first.cols == 0 || first.rows == 0) {
    throw Error(first.file.string() + ": no image size (Rows, Columns)");
  }
  const Eigen::Vector3d normal = first.row_dir.cross(first.col_dir);
  if (std::abs(normal.norm() - 1.0) > 1e-3) {
    throw Error(first.file.string() +
                ": ImageOrientationPatient is not two unit, orthogonal "
                "directions");
  }
  for (Slice& s : slices) {
    if (slices.size() > 1 && !s.has_geometry) {
      throw Error(s.file.string() +
                  ": no ImagePositionPatient/ImageOrientationPatient; the "
                  "slices cannot be stacked");
    }
    if (s.cols != first.cols || s.rows != first.rows || s.frames != 1) {
      throw Error(s.file.string() + ": " + std::to_string(s.cols) + "x" + std::to_string(s.rows) +
                  ", but " + first.file.filename().string() + " is " + std::to_string(first.cols) +
                  "x" + std::to_string(first.rows) + ": not one series of slices");
    }
    if ((s.row_dir - first.row_dir).norm() > 1e-3 || (s.col_dir - first.col_dir).norm() > 1e-3 ||
        std::abs(s.spacing_x - first.spacing_x) > 1e-4 ||
        std::abs(s.spacing_y - first.spacing_y) > 1e-4) {
      throw Error(s.file.string() + ": its orientation or pixel spacing differs from " +
                  first.file.filename().string() + "'s");
    }
    s.along = normal.dot(s.position);
  }
  std::sort(slices.begin(), slices.end(),
            [](const Slice& a, const Slice& b) { return a.along < b.along; });

  double step = first.thickness > 0 ? first.thickness : 1.0;
  if (slices.size() > 1) {
    std::vector<double> steps;
    for (std::size_t k = 1; k < slices.size(); ++k) {
      steps.push_back(slices[k].along - slices[k - 1].along);
    }
    std::vector<double> sorted = steps;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2),
                     sorted.end());
    step = sorted[sorted.size() / 2];
    for (std::size_t k = 1; k < slices.size(); ++k) {
      const Slice& a = slices[k - 1];
      const Slice& b = slices[k];
      const double d = steps[k - 1];
      if (d < 1e-3 * std::max(step, 1e-3) || (!a.sop.empty() && a.sop == b.sop)) {
        throw Error(b.file.string() + ": the same slice as " + a.file.string() + " (at " +
                    mm(b.along) + " along the normal)");
      }
      if (d > (1.0 + limits.spacing_tolerance) * step && d / step > 1.5) {
        throw Error(folder.string() + ": " + std::to_string(std::lround(d / step) - 1) +
                    " slice(s) missing between " + a.file.filename().string() + " (" + mm(a.along) +
                    ") and " + b.file.filename().string() + " (" + mm(b.along) +
                    "); the series' spacing is " + mm(step));
      }
      if (std::abs(d / step - 1.0) > limits.spacing_tolerance) {
        throw Error(folder.string() + ": uneven spacing: " + mm(d) + " between " +
                    a.file.filename().string() + " and " + b.file.filename().string() + ", " +
                    mm(step) + " elsewhere");
      }
    }
    // Slices stacked along their normal, or sheared: a tilted gantry.
    const Eigen::Vector3d run = slices.back().position - slices.front().position;
    const double along = slices.back().along - slices.front().along;
    const double sideways = (run - along * normal).norm();
    if (sideways > kMaxShear * along) {
      throw Error(folder.string() + ": the slices are not stacked along their normal (" +
                  mm(sideways) + " sideways over " + mm(along) +
                  "): a tilted gantry; resample the series to an orthogonal grid first");
    }
  }

  Volume v;
  v.nx = static_cast<int>(first.cols);
  v.ny = static_cast<int>(first.rows);
  v.nz = static_cast<int>(slices.size());
  const std::size_t bytes = v.voxels() * sizeof(float);
  if (bytes > limits.max_bytes) {
    throw Error(folder.string() + ": " + std::to_string(v.nx) + "x" + std::to_string(v.ny) + "x" +
                std::to_string(v.nz) + " voxels take " + std::to_string(bytes >> 20) +
                " MiB, more than the " + std::to_string(limits.max_bytes >> 20) +
                " MiB allowed; crop the series");
  }
  v.T_patient_voxel.setIdentity();
  v.T_patient_voxel.block<3, 1>(0, 0) = first.row_dir * first.spacing_x;
  v.T_patient_voxel.block<3, 1>(0, 1) = first.col_dir * first.spacing_y;
  v.T_patient_voxel.block<3, 1>(0, 2) = normal * step;
  v.T_patient_voxel.block<3, 1>(0, 3) = slices.front().position;
  v.modality = first.modality;
  v.description = first.description;
  v.source = folder.string();
  v.values.resize(v.voxels());
  const std::size_t per_slice = static_cast<std::size_t>(v.nx) * static_cast<std::size_t>(v.ny);
  for (std::size_t k = 0; k < slices.size(); ++k)
    decode(slices[k], v.values.data() + k * per_slice);
  return v;
}

}  // namespace ostd::volume
