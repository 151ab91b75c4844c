#pragma once
// The limits a YAML text must keep before cv::FileStorage parses it. OpenCV's YAML
// parser recurses once per nesting level (a calibration nested 40 000 levels deep, 80 KB,
// overflowed the stack: a crash on every start, even with a good history entry), keeps
// a key written twice as two entries of which the reader sees one, and reads an integer
// such as 4294967297 through a cast to int (it becomes 1) and 0640 as octal. This check
// walks the text once, by the same rules OpenCV's parser follows to find keys, values
// and collections, and refuses all of that with the line it is on.
#include <string>
#include <string_view>

namespace ostd::calibration {

// A calibration is four levels deep (the file's mapping, a matrix, its data); OpenCV's
// and ROS's tools write no deeper than that.
inline constexpr int kMaxYamlDepth = 16;

// Throws ostd::Error "WHERE:LINE: what is wrong" for: a collection nested deeper than
// kMaxYamlDepth; a top level that does not start at column 0 (OpenCV drops what follows
// at a smaller indent, or hangs), or text after a "---" on its line; an empty key; a key
// written twice in one mapping (naming both lines); an integer outside the range of int,
// or written with a leading zero (octal to OpenCV); a tag other than !!opencv-matrix (and
// the plain !!int, !!float, !!str, !!seq, !!map): OpenCV's !!binary base64 reader is not
// one a calibration needs. Anything else it leaves to OpenCV's parser, whose own errors
// the caller reports.
void check_yaml_limits(const std::string& where, std::string_view text);

}  // namespace ostd::calibration
