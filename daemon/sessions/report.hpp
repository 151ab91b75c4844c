#pragma once
// `ostd report`: the instructor's page of a drilling session — the final hole against
// the plan, the nerve, the deviations over the drilling and how well tracking held —
// as a PDF or PNG page (drawn with cairo), with the same figures machine-readable beside
// it (FILE.json, FILE.csv for a spreadsheet, FILE-frames.csv per frame).
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "daemon/sessions/session_file.hpp"

namespace ostd::sessions {

// The final hole against the plan (computed by the guidance module from the tip's path).
struct HoleFigures {
  double entry_deviation_mm = 0;   // the hole's entry from the planned entry
  double apex_deviation_mm = 0;    // the hole's deepest point from the planned apex
  double angle_deviation_deg = 0;  // the hole's axis from the planned axis
  double depth_error_mm = 0;       // depth reached minus planned depth (+: too deep)
};

// What the session's frames say, whatever was drilled.
struct SessionFigures {
  uint64_t frames = 0;
  double duration_s = 0;
  double jaw_lost_s = 0;  // the case's markers not tracked (lost or no camera)
  double jaw_low_confidence_s = 0;
  double tool_lost_s = 0;  // the handpiece not tracked
  // From the live guidance figures as shown: closest the tip came to the nerve, when
  // (seconds from the start), the time spent closer than the margin, and the alarms.
  std::optional<double> closest_nerve_mm;
  double closest_nerve_at_s = 0;
  double within_margin_s = 0;
  int alarms = 0;
};

// Frame intervals are attributed to the frame that starts them; the last frame gets the
// session's median interval.
SessionFigures session_figures(const RecordedSession& session);

struct ReportInput {
  const RecordedSession* session = nullptr;
  SessionFigures figures;
  std::optional<HoleFigures> hole;  // none: the drill never reached the entry
  double safety_margin_mm = 2.0;
  std::string case_name, trainee;
};

// Writes the page to `out` (.pdf or .png) and the figures beside it: the same name with
// .json and .csv, and -frames.csv. Throws ostd::Error naming a file that cannot be
// written or an extension that is neither.
void write_report(const ReportInput& input, const std::filesystem::path& out);

}  // namespace ostd::sessions
