#pragma once
// Reading and checking a case file (see config/cases/example/case.toml) → Case, with
// the rules of the config file: strict types, unknown keys are errors, every problem
// reported as FILE:LINE.
#include <cstdint>
#include <filesystem>
#include <string_view>

#include "daemon/config/case.hpp"
#include "daemon/config/diagnostic.hpp"

namespace ostd::config {

// A case lists a few objects and markers; its meshes are files of their own.
inline constexpr std::uintmax_t kMaxCaseBytes = 1 << 20;

// Mesh paths resolve against the case file's folder and must name existing regular
// files (their content is the mesh loader's to check). With a dictionary name
// (tracking.dictionary) the ids of the case's [[marker]] layout are checked against its
// size too.
Parsed<Case> parse_case_file(const std::filesystem::path& file, std::string_view dictionary = {});
Parsed<Case> parse_case_text(std::string_view text, const std::filesystem::path& file_for_messages,
                             std::string_view dictionary = {});

}  // namespace ostd::config
