#include "daemon/volume/nifti_volume.hpp"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <system_error>

#include <nifti1_io.h>
#include <zlib.h>

#include "daemon/common/error.hpp"

namespace ostd::volume {
namespace {

namespace fs = std::filesystem;

struct NiftiFree {
  void operator()(nifti_image* nim) const { nifti_image_free(nim); }
};
using NiftiImage = std::unique_ptr<nifti_image, NiftiFree>;

Eigen::Matrix4d from_mat44(const mat44& m) {
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) T(r, c) = m.m[r][c];
  }
  return T;
}

template <class T>
void scale_into(const void* data, std::size_t n, double slope, double inter, float* out) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    T v;
    std::memcpy(&v, bytes + i * sizeof(T), sizeof(T));
    out[i] = static_cast<float>(static_cast<double>(v) * slope + inter);
  }
}

// Whether the file starts with a NIfTI-1 header (its size, 348, in either byte order, and
// the magic of a one-file NIfTI-1). Checked before niftilib sees the file: for anything
// else niftilib prints its own errors on stderr, which is the daemon's journal. zlib reads
// plain and gzip-compressed files alike.
bool looks_like_nifti1(const fs::path& file) {
  gzFile f = gzopen(file.c_str(), "rb");
  if (f == nullptr) return false;
  nifti_1_header h{};
  const int n = gzread(f, &h, sizeof h);
  gzclose(f);
  if (n != static_cast<int>(sizeof h)) return false;
  const bool size_ok =
      h.sizeof_hdr == 348 || __builtin_bswap32(static_cast<uint32_t>(h.sizeof_hdr)) == 348;
  return size_ok && std::memcmp(h.magic, "n+1", 4) == 0;
}

}  // namespace

Volume read_nifti(const fs::path& file, const ReadLimits& limits) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw Error(file.string() + ": not a regular file");
  // niftilib reports its problems on stderr, which is the daemon's journal: the messages
  // that matter are this module's.
  nifti_set_debug_level(0);
  if (!looks_like_nifti1(file)) {
    throw Error(file.string() + ": not a NIfTI-1 volume (.nii or .nii.gz)");
  }
  NiftiImage header(nifti_image_read(file.c_str(), 0));
  if (!header || header->nifti_type != NIFTI_FTYPE_NIFTI1_1) {
    throw Error(file.string() + ": not a NIfTI-1 volume (.nii or .nii.gz)");
  }
  if (header->ndim > 3 && header->nt > 1) {
    throw Error(file.string() + ": " + std::to_string(header->ndim) +
                "-D (a time series?); a scan for the overlay is one 3-D volume");
  }
  Volume v;
  v.nx = header->nx;
  v.ny = std::max(1, header->ny);
  v.nz = std::max(1, header->nz);
  if (v.nx < 1) throw Error(file.string() + ": no voxels");
  const std::size_t bytes = v.voxels() * sizeof(float);
  if (bytes > limits.max_bytes) {
    throw Error(file.string() + ": " + std::to_string(v.nx) + "x" + std::to_string(v.ny) + "x" +
                std::to_string(v.nz) + " voxels take " + std::to_string(bytes >> 20) +
                " MiB, more than the " + std::to_string(limits.max_bytes >> 20) +
                " MiB allowed; crop the volume");
  }
  // An uncompressed file must hold what its header declares; niftilib would read the
  // missing part as zeros or fail without saying why.
  if (header->fname != nullptr && nifti_is_gzfile(header->fname) == 0) {
    const std::uintmax_t size = fs::file_size(file, ec);
    const auto needed =
        static_cast<std::uintmax_t>(header->iname_offset) +
        static_cast<std::uintmax_t>(header->nvox) * static_cast<std::uintmax_t>(header->nbyper);
    if (!ec && size < needed) {
      throw Error(file.string() + ": " + std::to_string(size) + " bytes, but its header needs " +
                  std::to_string(needed) + " (truncated)");
    }
  }
  NiftiImage image(nifti_image_read(file.c_str(), 1));
  if (!image || image->data == nullptr) {
    throw Error(file.string() + ": its data cannot be read (truncated or damaged)");
  }
  // Voxel → RAS: the sform where there is one (it may carry shear), else the qform, else
  // the voxel size alone (NIfTI's "method 1").
  Eigen::Matrix4d T_ras_voxel = Eigen::Matrix4d::Identity();
  if (image->sform_code > 0) {
    T_ras_voxel = from_mat44(image->sto_xyz);
  } else if (image->qform_code > 0) {
    T_ras_voxel = from_mat44(image->qto_xyz);
  } else {
    T_ras_voxel.diagonal().head<3>() << image->dx, image->dy, image->dz;
  }
  if (!T_ras_voxel.allFinite() ||
      std::abs(T_ras_voxel.topLeftCorner<3, 3>().determinant()) < 1e-12) {
    throw Error(file.string() + ": its sform/qform does not place the voxels (singular)");
  }
  Eigen::Matrix4d T_lps_ras = Eigen::Matrix4d::Identity();
  T_lps_ras(0, 0) = -1;
  T_lps_ras(1, 1) = -1;
  v.T_patient_voxel = T_lps_ras * T_ras_voxel;
  const double slope =
      image->scl_slope != 0 && std::isfinite(image->scl_slope) ? image->scl_slope : 1.0;
  const double inter = std::isfinite(image->scl_inter) ? image->scl_inter : 0.0;
  v.values.resize(v.voxels());
  const std::size_t n = v.voxels();
  switch (image->datatype) {
    case DT_INT8:
      scale_into<int8_t>(image->data, n, slope, inter, v.values.data());
      break;
    case DT_UINT8:
      scale_into<uint8_t>(image->data, n, slope, inter, v.values.data());
      break;
    case DT_INT16:
      scale_into<int16_t>(image->data, n, slope, inter, v.values.data());
      break;
    case DT_UINT16:
      scale_into<uint16_t>(image->data, n, slope, inter, v.values.data());
      break;
    case DT_INT32:
      scale_into<int32_t>(image->data, n, slope, inter, v.values.data());
      break;
    case DT_UINT32:
      scale_into<uint32_t>(image->data, n, slope, inter, v.values.data());
      break;
    case DT_FLOAT32:
      scale_into<float>(image->data, n, slope, inter, v.values.data());
      break;
    case DT_FLOAT64:
      scale_into<double>(image->data, n, slope, inter, v.values.data());
      break;
    default:
      throw Error(file.string() + ": data type " +
                  std::string(nifti_datatype_string(image->datatype)) +
                  " is not one a scan is stored in");
  }
  for (float x : v.values) {
    if (!std::isfinite(x)) throw Error(file.string() + ": holds values that are not numbers");
  }
  v.source = file.string();
  v.description = image->descrip;
  return v;
}

}  // namespace ostd::volume
