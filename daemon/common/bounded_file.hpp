#pragma once
// Reading a file that someone pushed to the box, before any parser sees a byte of it.
// A config path that names a FIFO must not block the daemon for ever, /dev/zero must not
// be read until memory runs out, and a log or an image given by mistake must not be
// loaded whole: so only a regular file is read, only up to a size cap its kind sets, and
// what is checked is the descriptor that is read (fstat after open), never a path that
// could be swapped in between.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace ostd {

// The whole content of `file`, at most `max_bytes` long. `what` names the kind of file
// in messages ("config file", "mesh"). Returns std::nullopt and sets `problem` (without
// the path: the caller's message format puts it) when the file is missing, is not a
// regular file (a folder, a FIFO, a device, a socket), cannot be read, or is larger
// than max_bytes, e.g. "cannot read config file: not a regular file (a FIFO)".
std::optional<std::string> try_read_bounded_file(const std::filesystem::path& file,
                                                 std::string_view what, std::uintmax_t max_bytes,
                                                 std::string& problem);

// The same, throwing ostd::Error "FILE: <problem>".
std::string read_bounded_file(const std::filesystem::path& file, std::string_view what,
                              std::uintmax_t max_bytes);

// For a file a library opens by its path itself (a video, through FFmpeg): the same
// checks without reading it. The problem as try_read_bounded_file gives it, empty when
// there is none.
std::string bounded_file_problem(const std::filesystem::path& file, std::string_view what,
                                 std::uintmax_t max_bytes);

// "12 KiB", "3.5 MiB": a size in messages.
std::string describe_bytes(std::uintmax_t bytes);

}  // namespace ostd
