#include "tests/volume/dicom_writer.hpp"

#include <cstring>
#include <stdexcept>

#include <gdcmAttribute.h>
#include <gdcmImage.h>
#include <gdcmImageWriter.h>
#include <gdcmUIDGenerator.h>

namespace ostd::test {

std::string new_uid() {
  gdcm::UIDGenerator generator;
  return generator.Generate();
}

void write_ct_slice(const std::filesystem::path& file, const CtSlice& s) {
  gdcm::ImageWriter writer;
  gdcm::Image& image = writer.GetImage();
  image.SetNumberOfDimensions(2);
  image.SetDimension(0, static_cast<unsigned>(s.cols));
  image.SetDimension(1, static_cast<unsigned>(s.rows));
  image.SetPixelFormat(gdcm::PixelFormat::INT16);
  image.SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
  image.SetOrigin(0, s.position.x());
  image.SetOrigin(1, s.position.y());
  image.SetOrigin(2, s.position.z());
  const double cosines[6] = {s.row_dir.x(), s.row_dir.y(), s.row_dir.z(),
                             s.col_dir.x(), s.col_dir.y(), s.col_dir.z()};
  image.SetDirectionCosines(cosines);
  image.SetSpacing(0, s.spacing_x);
  image.SetSpacing(1, s.spacing_y);
  image.SetSlope(s.slope);
  image.SetIntercept(s.intercept);
  gdcm::DataElement pixels(gdcm::Tag(0x7fe0, 0x0010));
  pixels.SetByteValue(reinterpret_cast<const char*>(s.stored.data()),
                      static_cast<uint32_t>(s.stored.size() * sizeof(int16_t)));
  image.SetDataElement(pixels);

  gdcm::DataSet& ds = writer.GetFile().GetDataSet();
  // Values are padded to an even length: UIDs with a NUL, text with a space.
  const auto put = [&ds](uint16_t group, uint16_t element, const std::string& value,
                         char pad = ' ') {
    gdcm::DataElement de(gdcm::Tag(group, element));
    std::string v = value;
    if (v.size() % 2) v += pad;
    de.SetByteValue(v.data(), static_cast<uint32_t>(v.size()));
    ds.Replace(de);
  };
  put(0x0008, 0x0016, "1.2.840.10008.5.1.4.1.1.2", '\0');  // CT Image Storage
  put(0x0008, 0x0018, s.sop_uid.empty() ? new_uid() : s.sop_uid, '\0');
  put(0x0008, 0x0060, "CT");
  put(0x0028, 0x0004, "MONOCHROME2");
  put(0x0008, 0x103e, s.description);
  put(0x0020, 0x000d, "1.2.826.0.1.3680043.10.1077.1", '\0');  // one study for every test
  put(0x0020, 0x000e, s.series_uid, '\0');
  put(0x0018, 0x0050, std::to_string(s.thickness));
  writer.SetFileName(file.c_str());
  if (!writer.Write()) throw std::runtime_error("GDCM cannot write " + file.string());
}

}  // namespace ostd::test
