#pragma once
// The SPAAM alignments file: one line per confirmed alignment, CSV with a header,
//
//   x_mm,y_mm,z_mm,u_px,v_px
//   112.4,-8.1,402.7,215.0,120.0
//
// (x, y, z) is the aligned marker point in the tracking camera's coordinates at the moment
// of the confirmation (mm; the known marker point moved by that moment's T_cam_marker),
// (u, v) the display pixel of the crosshair. The columns may come in any order; blank
// lines and lines starting with # are skipped. The live flow on the box writes the same
// file, so alignments from either source go through `ostd calibrate spaam`.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/model/spaam_solver.hpp"

namespace ostd::calibration {

// A session of alignments is some tens of lines; the caps keep a wrong file from being read
// or solved whole.
inline constexpr std::uintmax_t kMaxSpaamBytes = 4 * 1024 * 1024;
inline constexpr std::size_t kMaxSpaamPoints = 10000;

// Throws ostd::Error starting with "FILE:LINE:" (or "FILE:" when the file cannot be read:
// missing, not a regular file, over kMaxSpaamBytes) for a wrong header (naming the
// missing, unknown or repeated column), a line without exactly one value per column, a
// value that is not a finite number or is beyond 1e5 mm or 1e6 px (naming its column), or
// more than kMaxSpaamPoints alignments.
std::vector<model::SpaamCorrespondence> read_spaam_points(const std::filesystem::path& file);
// The same for text in memory; `name` stands for the file in messages.
std::vector<model::SpaamCorrespondence> parse_spaam_points(std::string_view text,
                                                           const std::string& name);

// Writes `points` in the format above (17 significant digits, so that reading it back
// gives the same numbers). Throws ostd::Error when the file cannot be written.
void write_spaam_points(const std::filesystem::path& file,
                        std::span<const model::SpaamCorrespondence> points);

}  // namespace ostd::calibration
