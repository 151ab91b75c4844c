#pragma once
// Where a case's objects and markers sit: a position and three rotations, as the case
// file writes them, → the 4×4 transform the tracker and renderer use.
#include <array>

namespace ostd::config {

// T = Trans(position) · Rz · Ry · Rx, i.e. rotate about x, then y, then z (degrees),
// then translate (millimetres). Row-major 4×4, the layout of CaseObject::T_marker_object
// and LayoutMarker::T_case_marker.
std::array<double, 16> marker_from_object(const std::array<double, 3>& position_mm,
                                          const std::array<double, 3>& rotation_deg);

}  // namespace ostd::config
