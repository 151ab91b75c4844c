#pragma once
// `ostd bench render`: the paper's Fig. 6 — frames per second against the volume's size and
// the display's resolution — on this machine's GL ES (Mesa's llvmpipe on a development
// machine, the box's GPU on the box). A phantom of a jaw (an arch of bone around a nerve
// canal, in air) at 64³ to 256³ voxels, drawn over the same 60 mm at every size, with and
// without shading, beside the case's surfaces alone; each at 430×240 (the microdisplay) up
// to 1280×720. Figures only; nothing here passes or fails.
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "overlay/renderer.hpp"

namespace ostd::bench {

struct RenderBenchmarkOptions {
  std::vector<std::pair<int, int>> displays = {{430, 240}, {640, 360}, {854, 480}, {1280, 720}};
  std::vector<int> volume_sides = {64, 128, 192, 256};
  int frames = 20;                             // timed per configuration, after two untimed
  std::vector<overlay::SceneObject> surfaces;  // the case's meshes, for "surfaces alone"
  // The case's own scan ([volume]), timed with the surfaces at its own quality and at half
  // its resolution ("case scan", "case scan@1/2"); not part of the plot.
  std::optional<overlay::SceneVolume> case_scan;
};

struct RenderRow {
  int width = 0, height = 0;
  int side = 0;      // voxels a side; 0 for surfaces alone
  std::string mode;  // "surfaces", "volume", "volume+shading"
  double ms_p50 = 0, ms_p90 = 0;
  double fps() const { return ms_p50 > 0 ? 1000.0 / ms_p50 : 0; }
};

// The jaw phantom at side³ voxels over a 60 mm cube, placed in the case frame where the
// example case's jaw lies.
overlay::VolumeImage jaw_phantom(int side);

std::vector<RenderRow> run_render_benchmark(const RenderBenchmarkOptions& options);
void print_render_table(std::ostream& out, const std::vector<RenderRow>& rows);
// One panel per display resolution: fps against voxels a side, one line per mode. Throws
// ostd::Error when the file cannot be written.
void write_fig6_plot(const std::filesystem::path& png, const std::vector<RenderRow>& rows);

}  // namespace ostd::bench
