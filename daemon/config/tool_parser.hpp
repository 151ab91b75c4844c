#pragma once
// Reading and checking a tool file (config/tools/handpiece.toml) → Tool, and a tool
// calibration file → ToolCalibration (and writing one), with the rules of the config
// file: strict types, unknown keys are errors, every problem reported as FILE:LINE with
// the key and what was expected.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "daemon/config/diagnostic.hpp"
#include "daemon/config/tool.hpp"

namespace ostd::config {

// A tool file lists a few markers; a calibration file a few numbers.
inline constexpr std::uintmax_t kMaxToolBytes = 64 * 1024;

// With a dictionary name (tracking.dictionary) the markers' ids are checked against its
// size too.
Parsed<Tool> parse_tool_file(const std::filesystem::path& file, std::string_view dictionary = {});
Parsed<Tool> parse_tool_text(std::string_view text, const std::filesystem::path& file_for_messages,
                             std::string_view dictionary = {});

Parsed<ToolCalibration> parse_tool_calibration_file(const std::filesystem::path& file);
Parsed<ToolCalibration> parse_tool_calibration_text(std::string_view text,
                                                    const std::filesystem::path& file_for_messages);
// The file text of a tool calibration, which parse_tool_calibration_text reads back to
// the same values (numbers written with 17 significant digits).
std::string format_tool_calibration(const ToolCalibration& calibration);

}  // namespace ostd::config
