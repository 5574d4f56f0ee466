#pragma once
/// report.html: a self-contained page (inline SVG plots and PNG views, no script, no server)
/// beside a run's or a sweep's results, for a browser opened on the file.
#include <string>
#include <vector>

namespace scanbench {

/// From a `run` directory's report.json, trajectories, changes.ply and road_profile.csv: the
/// score tables, the trajectory (top view, and its error along and across the track), the
/// changes over the track (added red, gone blue) and the road's measured profiles.
/// The truth is `truth_dataset`'s (default: the run's inspection/).
void writeRunReportHtml(const std::string& run_dir, const std::string& truth_dataset = "");

/// From a sweep directory's results.csv: the results table, for two varied axes the heatmaps of
/// recall and ATE and the frontier (per value of the second axis, the highest value of the
/// first with recall of 0.95 or more), and what the rig writes.
void writeSweepReportHtml(const std::string& sweep_dir);

/// One line of a plot.
struct PlotSeries {
  std::string label, color;  ///< color: any SVG color ("#1f77b4")
  std::vector<double> x, y;
};

/// A line plot as a standalone SVG element (axes with round ticks, a legend on the right).
std::string svgLinePlot(const std::vector<PlotSeries>& series, const std::string& xlabel, const std::string& ylabel,
                        int width = 900, int height = 300);

}  // namespace scanbench
