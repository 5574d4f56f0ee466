#include "bench/HtmlReport.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "bench/JsonFiles.hpp"
#include "bench/ReportFiles.hpp"
#include "core/AtomicFile.hpp"
#include "core/PointMap.hpp"
#include "core/Pose.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace scanbench {

namespace {

std::string escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

std::string fmt(double v, int digits = 3) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

std::string base64(const std::vector<unsigned char>& data) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((data.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < data.size(); i += 3) {
    const unsigned v = unsigned(data[i]) << 16 | (i + 1 < data.size() ? unsigned(data[i + 1]) << 8 : 0u) |
                       (i + 2 < data.size() ? unsigned(data[i + 2]) : 0u);
    out += t[v >> 18 & 63];
    out += t[v >> 12 & 63];
    out += i + 1 < data.size() ? t[v >> 6 & 63] : '=';
    out += i + 2 < data.size() ? t[v & 63] : '=';
  }
  return out;
}

const char* kStyle = R"(<style>
body { font-family: sans-serif; margin: 1.5em; color: #222; max-width: 1200px; }
h1 { font-size: 1.4em; } h2 { font-size: 1.15em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 2px 8px; text-align: right; }
th { background: #f0f0f0; } td.l, th.l { text-align: left; }
.note { color: #666; font-size: 0.85em; } svg { background: #fff; } img { max-width: 100%; border: 1px solid #ccc; }
</style>
)";

using Series = PlotSeries;

}  // namespace

std::string svgLinePlot(const std::vector<PlotSeries>& series, const std::string& xlabel, const std::string& ylabel,
                        int width, int height) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : series)
    for (std::size_t i = 0; i < s.x.size(); ++i)
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
        x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]), y0 = std::min(y0, s.y[i]), y1 = std::max(y1, s.y[i]);
  if (!std::isfinite(x0)) return "<p class=\"note\">(no data)</p>";
  if (x1 - x0 < 1e-12) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 < 1e-12) y0 -= 0.5, y1 += 0.5;
  const double ml = 70, mr = 140, mt = 10, mb = 40, pw = width - ml - mr, ph = height - mt - mb;
  const auto X = [&](double x) { return ml + (x - x0) / (x1 - x0) * pw; };
  const auto Y = [&](double y) { return mt + ph - (y - y0) / (y1 - y0) * ph; };
  const auto ticks = [](double a, double b) {
    const double raw = (b - a) / 6, mag = std::pow(10.0, std::floor(std::log10(raw)));
    const double step = raw / mag < 2 ? 2 * mag : raw / mag < 5 ? 5 * mag : 10 * mag;
    std::vector<double> t;
    for (double v = std::ceil(a / step) * step; v <= b + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 ? 0 : v);
    return t;
  };
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height << "\">\n";
  o << "<rect x=\"" << ml << "\" y=\"" << mt << "\" width=\"" << pw << "\" height=\"" << ph
    << "\" fill=\"none\" stroke=\"#888\"/>\n";
  for (double t : ticks(x0, x1))
    o << "<line x1=\"" << X(t) << "\" y1=\"" << mt << "\" x2=\"" << X(t) << "\" y2=\"" << mt + ph
      << "\" stroke=\"#eee\"/><text x=\"" << X(t) << "\" y=\"" << mt + ph + 15
      << "\" font-size=\"11\" text-anchor=\"middle\">" << t << "</text>\n";
  for (double t : ticks(y0, y1))
    o << "<line x1=\"" << ml << "\" y1=\"" << Y(t) << "\" x2=\"" << ml + pw << "\" y2=\"" << Y(t)
      << "\" stroke=\"#eee\"/><text x=\"" << ml - 5 << "\" y=\"" << Y(t) + 4
      << "\" font-size=\"11\" text-anchor=\"end\">" << t << "</text>\n";
  o << "<text x=\"" << ml + pw / 2 << "\" y=\"" << height - 5 << "\" font-size=\"12\" text-anchor=\"middle\">"
    << escape(xlabel) << "</text>\n<text transform=\"translate(14," << mt + ph / 2
    << ") rotate(-90)\" font-size=\"12\" text-anchor=\"middle\">" << escape(ylabel) << "</text>\n";
  int k = 0;
  for (const auto& s : series) {
    o << "<polyline fill=\"none\" stroke=\"" << s.color << "\" stroke-width=\"1.3\" points=\"";
    // At most ~2000 vertices a line.
    const std::size_t step = std::max<std::size_t>(1, s.x.size() / 2000);
    for (std::size_t i = 0; i < s.x.size(); i += step)
      if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) o << fmt(X(s.x[i]), 1) << "," << fmt(Y(s.y[i]), 1) << " ";
    o << "\"/>\n<line x1=\"" << ml + pw + 10 << "\" y1=\"" << mt + 12 + 16 * k << "\" x2=\"" << ml + pw + 30
      << "\" y2=\"" << mt + 12 + 16 * k << "\" stroke=\"" << s.color << "\" stroke-width=\"2\"/><text x=\""
      << ml + pw + 34 << "\" y=\"" << mt + 16 + 16 * k << "\" font-size=\"11\">" << escape(s.label) << "</text>\n";
    ++k;
  }
  o << "</svg>\n";
  return o.str();
}

namespace {

/// A table of key/value rows.
std::string keyValues(const std::vector<std::pair<std::string, std::string>>& rows) {
  std::ostringstream o;
  o << "<table>\n";
  for (const auto& [k, v] : rows)
    if (!v.empty()) o << "<tr><th class=\"l\">" << escape(k) << "</th><td>" << escape(v) << "</td></tr>\n";
  o << "</table>\n";
  return o.str();
}


/// The changes over the track seen from above: each map point in its PLY color (changed points
/// are red where added, blue where gone), the highest point of a pixel on top.
std::string topViewPng(const std::string& ply) {
  const std::vector<MapPoint> pts = readPly(ply);
  if (pts.empty()) return "";
  Eigen::Vector3f lo = pts[0].position, hi = lo;
  for (const auto& p : pts) lo = lo.cwiseMin(p.position), hi = hi.cwiseMax(p.position);
  const double extent = std::max(hi.x() - lo.x(), hi.y() - lo.y());
  const double mpp = std::clamp(extent / 2400.0, 0.002, 0.05);
  const int w = int((hi.x() - lo.x()) / mpp) + 1, h = int((hi.y() - lo.y()) / mpp) + 1;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat top(h, w, CV_32F, cv::Scalar(-1e9f));
  for (const auto& p : pts) {
    const int u = int((p.position.x() - lo.x()) / mpp), v = h - 1 - int((p.position.y() - lo.y()) / mpp);
    if (p.position.z() < top.at<float>(v, u)) continue;
    top.at<float>(v, u) = p.position.z();
    img.at<cv::Vec3b>(v, u) = cv::Vec3b(p.rgb[2], p.rgb[1], p.rgb[0]);
  }
  // Red and blue points drawn larger, so that a change of a few points shows at this scale.
  cv::Mat marks = img.clone();
  for (const auto& p : pts) {
    const bool red = p.rgb[0] == 255 && p.rgb[1] == 0 && p.rgb[2] == 0;
    const bool blue = p.rgb[0] == 0 && p.rgb[1] == 0 && p.rgb[2] == 255;
    if (!red && !blue) continue;
    const int u = int((p.position.x() - lo.x()) / mpp), v = h - 1 - int((p.position.y() - lo.y()) / mpp);
    cv::circle(marks, {u, v}, 3, red ? cv::Scalar(0, 0, 255) : cv::Scalar(255, 0, 0), cv::FILLED);
  }
  std::vector<unsigned char> png;
  cv::imencode(".png", marks, png);
  char caption[160];
  std::snprintf(caption, sizeof caption, "map frame, %.1f mm per pixel, x to the right", mpp * 1e3);
  return "<img alt=\"changes seen from above\" src=\"data:image/png;base64," + base64(png) + "\"/><p class=\"note\">" +
         caption + "</p>\n";
}

void commitHtml(const std::string& path, const std::string& body, const std::string& title) {
  AtomicOfstream f(path);
  f.stream() << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" << escape(title) << "</title>\n"
             << kStyle << "</head><body>\n"
             << body << "</body></html>\n";
  f.commit();
}

}  // namespace

void writeRunReportHtml(const std::string& dir, const std::string& truth_dataset) {
  const json r = readJson(dir + "/report.json");
  const json sc = r.value("scenario", json::object());
  std::ostringstream o;
  const std::string title = "scanbench run " + sc.value("name", fs::path(dir).filename().string());
  o << "<h1>" << escape(title) << "</h1>\n<p>" << escape(sc.value("world", "")) << ", "
    << fmt(jsonNumber(sc, {"length_m"}), 1) << " m, " << fmt(jsonNumber(sc, {"speed_mps"}), 2) << " m/s, "
    << fmt(jsonNumber(sc, {"fps"}), 1) << " FPS, " << int(jsonNumber(sc, {"cameras"})) << " cameras, seed "
    << (sc.contains("seed") ? sc["seed"].dump() : std::string("?")) << "; registration "
    << escape(sc.value("registration", "")) << " / " << escape(sc.value("mapping", "")) << ", inspection "
    << escape(sc.value("inspection", "")) << ".</p>\n";

  const json t = r.value("trajectory", json::object());
  o << "<h2>Trajectory (inspection run, in the prior map)</h2>\n"
    << keyValues({{"ATE RMSE (mm)", fmt(jsonNumber(t, {"ate_rmse_m"}) * 1e3)},
                  {"ATE max (mm)", fmt(jsonNumber(t, {"ate_max_m"}) * 1e3)},
                  {"RPE per frame (mm / deg)", fmt(jsonNumber(t, {"rpe_trans_rmse_m"}) * 1e3) + " / " +
                                                   fmt(jsonNumber(t, {"rpe_rot_rmse_deg"}), 4)},
                  {"drift (%)", fmt(jsonNumber(t, {"drift_percent"}), 4)},
                  {"along-track drift (%)", fmt(jsonNumber(t, {"along_track_drift_percent"}), 4)},
                  {"cross-track RMSE (mm)", fmt(jsonNumber(t, {"cross_track_rmse_m"}) * 1e3)},
                  {"failed frames", t.contains("failed_frames") ? t["failed_frames"].dump() + " of " + t.value("frames", t.value("poses", json(0))).dump() : ""},
                  {"survey ATE RMSE (mm)", fmt(jsonNumber(r, {"survey", "trajectory", "ate_rmse_m"}) * 1e3)}});
  // The estimate in the world against the truth, and its error along and across the track.
  const std::string cam = t.value("camera", "cam0");
  const std::string est_path = dir + "/" + cam + "/trajectory.txt", truth_path = (truth_dataset.empty() ? dir + "/inspection" : truth_dataset) + "/" + cam + "/groundtruth.txt";
  if (fs::exists(est_path) && fs::exists(truth_path) && t.contains("T_world_map")) {
    const Trajectory est = readTumTrajectory(est_path), truth = readTumTrajectory(truth_path);
    const Eigen::Isometry3d T_wm = worldFromMap(r);
    Series te{"truth", "#222", {}, {}}, ee{"estimate", "#d62728", {}, {}};
    Series along{"along track", "#1f77b4", {}, {}}, cross{"across track", "#ff7f0e", {}, {}}, up{"vertical", "#2ca02c", {}, {}};
    for (std::size_t i = 0; i < truth.size(); ++i) {
      te.x.push_back(truth[i].T.translation().x());
      te.y.push_back(truth[i].T.translation().y());
    }
    std::size_t j = 0;
    double dist = 0;
    for (const auto& e : est) {
      while (j + 1 < truth.size() && truth[j + 1].t <= e.t + 1e-9) {
        dist += (truth[j + 1].T.translation() - truth[j].T.translation()).norm();
        ++j;
      }
      if (std::abs(truth[j].t - e.t) > 0.01) continue;
      const Eigen::Vector3d p = T_wm * e.T.translation(), q = truth[j].T.translation();
      ee.x.push_back(p.x());
      ee.y.push_back(p.y());
      const Eigen::Vector3d next = truth[std::min(j + 1, truth.size() - 1)].T.translation();
      const Eigen::Vector3d prev = truth[j > 0 ? j - 1 : 0].T.translation();
      Eigen::Vector3d tangent = next - prev;
      if (tangent.norm() < 1e-9) continue;
      tangent.normalize();
      const Eigen::Vector3d side = Eigen::Vector3d::UnitZ().cross(tangent).normalized();
      const Eigen::Vector3d err = p - q;
      along.x.push_back(dist), along.y.push_back(err.dot(tangent) * 1e3);
      cross.x.push_back(dist), cross.y.push_back(err.dot(side) * 1e3);
      up.x.push_back(dist), up.y.push_back(err.dot(side.cross(tangent)) * 1e3);
    }
    o << "<p>Camera " << escape(cam) << " from above (world frame, metres):</p>\n"
      << svgLinePlot({te, ee}, "x (m)", "y (m)", 900, 260)
      << "<p>Its error against the truth, by distance travelled:</p>\n"
      << svgLinePlot({along, cross, up}, "distance (m)", "error (mm)");
  }

  const json d = r.value("defects", json::object());
  if (!d.empty()) {
    o << "<h2>Defects</h2>\n"
      << keyValues({{"true / detected", d.contains("truth") ? std::to_string(d["truth"].size()) + " / " +
                                                                   std::to_string(d.value("detected", json::array()).size())
                                                             : ""},
                    {"precision", fmt(jsonNumber(d, {"precision"}))},
                    {"recall", fmt(jsonNumber(d, {"recall"}))},
                    {"recall of those a camera saw", fmt(jsonNumber(d, {"recall_observable"}))},
                    {"F1", fmt(jsonNumber(d, {"f1"}))},
                    {"match tolerance (m)", fmt(jsonNumber(d, {"match_tolerance_m"}))}});
    if (d.contains("by_type") && !d["by_type"].empty()) {
      o << "<table><tr><th class=\"l\">type</th><th>true</th><th>detected</th><th>precision</th><th>recall</th>"
           "<th>F1</th><th>position error (mm)</th><th>height error (mm)</th></tr>\n";
      for (const auto& [type, s] : d["by_type"].items())
        o << "<tr><td class=\"l\">" << escape(type) << "</td><td>" << s.value("truth", json(0)).dump() << "</td><td>"
          << s.value("detected", json(0)).dump() << "</td><td>" << fmt(jsonNumber(s, {"precision"}), 2) << "</td><td>"
          << fmt(jsonNumber(s, {"recall"}), 2) << "</td><td>" << fmt(jsonNumber(s, {"f1"}), 2) << "</td><td>"
          << fmt(jsonNumber(s, {"position_error_mean_m"}) * 1e3, 1) << "</td><td>" << fmt(jsonNumber(s, {"height_error_mean_mm"}), 1)
          << "</td></tr>\n";
      o << "</table>\n";
    }
    o << "<table><tr><th class=\"l\">true defect</th><th>x (m)</th><th>y (m)</th><th>height (mm)</th>"
         "<th>frames seeing it</th><th class=\"l\">found</th></tr>\n";
    for (const auto& e : d.value("truth", json::array()))
      o << "<tr><td class=\"l\">" << escape(e.value("type", "")) << "</td><td>" << fmt(jsonNumber(e, {"x"})) << "</td><td>"
        << fmt(jsonNumber(e, {"y"})) << "</td><td>" << fmt(jsonNumber(e, {"height_mm"}), 1) << "</td><td>"
        << e.value("observed_frames", json(0)).dump() << "</td><td class=\"l\">"
        << (e.value("detected", false) ? "yes" : "no") << "</td></tr>\n";
    o << "</table>\n";
  }
  if (fs::exists(dir + "/changes.ply"))
    o << "<h2>Changes against the prior map</h2>\n<p>Added material red, material gone blue.</p>\n"
      << topViewPng(dir + "/changes.ply");

  const json m = r.value("map", json::object());
  if (!m.empty())
    o << "<h2>Map accuracy (prior map against the true surface)</h2>\n"
      << keyValues({{"RMS (mm)", fmt(jsonNumber(m, {"rms_mm"}))},
                    {"median |d| (mm)", fmt(jsonNumber(m, {"median_abs_mm"}))},
                    {"95th percentile |d| (mm)", fmt(jsonNumber(m, {"p95_abs_mm"}))},
                    {"points", m.value("points", json(0)).dump()}});

  const json rough = r.value("roughness", json::object());
  if (!rough.empty()) {
    std::vector<std::pair<std::string, std::string>> rows;
    for (const char* side : {"left", "right"}) {
      const std::string s = side;
      rows.push_back({"IRI " + s + " (m/km)", fmt(jsonNumber(rough, {("iri_" + s + "_m_per_km").c_str()})) + " (truth " +
                                                 fmt(jsonNumber(rough, {("truth_iri_" + s + "_m_per_km").c_str()})) + ", " +
                                                 fmt(jsonNumber(rough, {("iri_" + s + "_error_percent").c_str()}), 1) + " %)"});
    }
    o << "<h2>Road roughness</h2>\n" << keyValues(rows);
  }
  if (fs::exists(dir + "/road_profile.csv")) {
    const auto [header, rows] = readNumericCsv(dir + "/road_profile.csv");
    Series left{"left wheel path", "#1f77b4", {}, {}}, right{"right wheel path", "#ff7f0e", {}, {}};
    for (const auto& row : rows)
      if (row.size() >= 3) {
        left.x.push_back(row[0]), left.y.push_back(row[1] * 1e3);
        right.x.push_back(row[0]), right.y.push_back(row[2] * 1e3);
      }
    o << "<p>The measured profiles (road_profile.csv):</p>\n" << svgLinePlot({left, right}, "station (m)", "elevation (mm)");
  }
  const json tm = r.value("timing", json::object());
  o << "<h2>Timing</h2>\n"
    << keyValues({{"simulated frames per second", fmt(jsonNumber(tm, {"sim_frames_per_s"}), 1)},
                  {"registration ms per frame (mean)", fmt(jsonNumber(tm, {"registration_ms_per_frame"}), 1)},
                  {"registration ms per frame (median)", fmt(jsonNumber(tm, {"registration_ms_median"}), 1)},
                  {"dataset bytes (both runs)", fmt(jsonNumber(tm, {"dataset_bytes"}) / 1048576.0, 1) + " MB"}});
  o << "<p class=\"note\">Written by scanbench from report.json; every figure is this run's.</p>\n";
  commitHtml(dir + "/report.html", o.str(), title);
}

namespace {

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int column(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : int(it - header.begin());
  }
};

std::vector<std::string> splitCsvLine(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
      else if (c == '"') quoted = false;
      else cur += c;
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      out.push_back(cur), cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

Csv readCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": not found");
  Csv csv;
  std::string line;
  if (std::getline(in, line)) csv.header = splitCsvLine(line);
  while (std::getline(in, line))
    if (!line.empty()) csv.rows.push_back(splitCsvLine(line));
  return csv;
}

double toNumber(const std::string& s) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  return end == s.c_str() ? NAN : v;
}

/// Red (0) to green (1) for recall, a light background.
std::string shade(double v, bool high_good, double lo, double hi) {
  if (!std::isfinite(v) || !(hi > lo)) return "";
  double a = std::clamp((v - lo) / (hi - lo), 0.0, 1.0);
  if (!high_good) a = 1 - a;
  char b[64];
  std::snprintf(b, sizeof b, " style=\"background: hsl(%d, 70%%, 80%%)\"", int(a * 120));
  return b;
}

}  // namespace

void writeSweepReportHtml(const std::string& dir) {
  const Csv csv = readCsv(dir + "/results.csv");
  const int status = csv.column("status"), frames = csv.column("frames");
  if (status < 0 || frames < 0) throw InputError(dir + "/results.csv: not a sweep's results");
  std::vector<std::string> axes(csv.header.begin() + status + 1, csv.header.begin() + frames);
  std::ostringstream o;
  const std::string title = "scanbench sweep " + fs::path(dir).filename().string();
  o << "<h1>" << escape(title) << "</h1>\n";
  int done = 0;
  for (const auto& row : csv.rows) done += row[status] == "done";
  o << "<p>" << done << " of " << csv.rows.size() << " cases done.</p>\n";
  const std::string recall = csv.column("raised_spike_recall") >= 0 ? "raised_spike_recall" : "defects_recall";
  // Varied axes: x is the speed when the sweep varies it.
  std::vector<std::string> varied;
  for (const auto& a : axes) {
    std::set<std::string> values;
    for (const auto& row : csv.rows) values.insert(row[csv.column(a)]);
    if (values.size() > 1) varied.push_back(a);
  }
  // x: the speed when the sweep varies it; y: the first other axis not varied together with x
  // (one axis of several keys).
  std::string x, y;
  if (!varied.empty()) {
    x = std::find(varied.begin(), varied.end(), "vehicle.speed_mps") != varied.end() ? "vehicle.speed_mps" : varied[0];
    const auto follows_x = [&](const std::string& k) {
      std::map<std::string, std::string> seen;
      for (const auto& row : csv.rows)
        if (seen.emplace(row[csv.column(x)], row[csv.column(k)]).first->second != row[csv.column(k)]) return false;
      return true;
    };
    for (const auto& k : varied)
      if (k != x && !follows_x(k) && y.empty()) y = k;
  }
  if (!y.empty()) {
    std::set<double> xs, ys;
    std::map<std::pair<double, double>, const std::vector<std::string>*> grid;
    for (const auto& row : csv.rows) {
      if (row[status] != "done") continue;
      const double xv = toNumber(row[csv.column(x)]), yv = toNumber(row[csv.column(y)]);
      xs.insert(xv), ys.insert(yv);
      grid[{xv, yv}] = &row;
    }
    for (const auto& [column, label, high_good] :
         {std::tuple<std::string, std::string, bool>{recall, recall, true},
          {recall.substr(0, recall.size() - 6) + "precision", recall.substr(0, recall.size() - 6) + "precision", true},
          {"ate_rmse_mm", "ATE RMSE (mm)", false},
          {"failed_frames", "failed registrations", false}, {"storage_gb_per_km", "written, GB per km", false}}) {
      const int c = csv.column(column);
      if (c < 0) continue;
      double lo = INFINITY, hi = -INFINITY;
      for (const auto& [k, row] : grid) {
        const double v = toNumber((*row)[c]);
        if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
      }
      const bool unit = column.size() > 7 && (column.rfind("recall") == column.size() - 6 ||
                                              column.rfind("precision") == column.size() - 9);
      if (unit) lo = 0, hi = 1;
      o << "<h2>" << escape(label) << "</h2>\n<table><tr><th class=\"l\">" << escape(y) << " \\ " << escape(x) << "</th>";
      for (double xv : xs) o << "<th>" << fmt(xv, 3) << "</th>";
      o << "</tr>\n";
      for (auto it = ys.rbegin(); it != ys.rend(); ++it) {
        o << "<tr><th class=\"l\">" << fmt(*it, 3) << "</th>";
        for (double xv : xs) {
          const auto g = grid.find({xv, *it});
          const double v = g == grid.end() ? NAN : toNumber((*g->second)[c]);
          o << "<td" << shade(v, high_good, lo, hi) << ">" << fmt(v, unit ? 2 : 1) << "</td>";
        }
        o << "</tr>\n";
      }
      o << "</table>\n";
    }
    // The frontier: per y, the highest x reaching the recall threshold with every lower x too.
    const int rc = csv.column(recall);
    if (rc >= 0) {
      o << "<h2>Frontier</h2>\n<p>Per " << escape(y) << ", the highest " << escape(x) << " with " << escape(recall)
        << " of 0.95 or more (at it and every lower value).</p>\n<table><tr><th class=\"l\">" << escape(y)
        << "</th><th>highest " << escape(x) << "</th></tr>\n";
      for (double yv : ys) {
        std::string best = "none";
        for (double xv : xs) {
          const auto g = grid.find({xv, yv});
          if (g == grid.end() || !(toNumber((*g->second)[rc]) >= 0.95)) break;
          best = fmt(xv, 3);
        }
        o << "<tr><td class=\"l\">" << fmt(yv, 3) << "</td><td>" << best << "</td></tr>\n";
      }
      o << "</table>\n";
    }
  }
  o << "<h2>Every case</h2>\n<table><tr>";
  std::vector<int> shown;
  for (std::size_t c = 0; c < csv.header.size(); ++c) {
    const std::string& h = csv.header[c];
    if (int(c) <= frames || h == recall || h == "ate_rmse_mm" || h == "failed_frames" || h == "defects_precision" ||
        h == "min_detected_spike_mm" || h == "storage_mb_s" || h == "storage_gb_per_km" || h == "bandwidth_eq41_mb_s" ||
        h == "runtime_s" || h == "error")
      shown.push_back(int(c));
  }
  for (int c : shown) o << "<th>" << escape(csv.header[c]) << "</th>";
  o << "</tr>\n";
  for (const auto& row : csv.rows) {
    o << "<tr>";
    for (int c : shown)
      o << "<td" << (csv.header[c] == recall ? shade(toNumber(row[c]), true, 0, 1) : std::string()) << ">"
        << escape(c < int(row.size()) ? row[c] : "") << "</td>";
    o << "</tr>\n";
  }
  o << "</table>\n<p class=\"note\">Each case's own report: cases/CASE/report.html.</p>\n";
  commitHtml(dir + "/report.html", o.str(), title);
}

}  // namespace scanbench
