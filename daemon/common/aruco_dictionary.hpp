#pragma once
// OpenCV's predefined ArUco dictionaries by the names the config and the command line use
// ("DICT_4X4_50", …). One table for the simulator, the tracker and the calibration
// boards, so a name means the same everywhere. Header-only: it needs OpenCV's enum, not
// its library, and every module that names a dictionary links OpenCV anyway.
#include <string>

#include <opencv2/aruco/dictionary.hpp>

#include "daemon/common/error.hpp"

namespace ostd {

struct NamedArucoDictionary {
  const char* name;
  cv::aruco::PREDEFINED_DICTIONARY_NAME id;
};

inline constexpr NamedArucoDictionary kArucoDictionaries[] = {
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
    {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
    {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
    {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
    {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
    {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
    {"DICT_APRILTAG_16h5", cv::aruco::DICT_APRILTAG_16h5},
    {"DICT_APRILTAG_25h9", cv::aruco::DICT_APRILTAG_25h9},
    {"DICT_APRILTAG_36h10", cv::aruco::DICT_APRILTAG_36h10},
    {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11},
};

// OpenCV's id of the dictionary; throws ostd::Error listing the accepted names.
inline int aruco_dictionary_id(const std::string& name) {
  for (const auto& d : kArucoDictionaries) {
    if (name == d.name) return d.id;
  }
  std::string names;
  for (const auto& d : kArucoDictionaries) {
    names += std::string(names.empty() ? "" : ", ") + d.name;
  }
  throw Error("unknown ArUco dictionary \"" + name + "\"; expected one of " + names);
}

}  // namespace ostd
