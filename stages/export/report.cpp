// report.html: one self-contained file (no scripts, no external resources): the summary table
// and four inline SVG plots — GA convergence, views per sample, a top-down coverage map with the
// path over it, energy per leg.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "common/error.h"
#include "stages/export/writers.h"

namespace viewtour {

namespace {

std::string Esc(const std::string& s) {
  std::string r;
  for (char c : s) {
    if (c == '&') r += "&amp;";
    else if (c == '<') r += "&lt;";
    else if (c == '>') r += "&gt;";
    else if (c == '"') r += "&quot;";
    else r += c;
  }
  return r;
}

std::string Num(double v) {
  if (!std::isfinite(v)) return "–";
  if (v == 0) v = 0;  // no "-0"
  double a = std::fabs(v);
  char buf[64];
  if (a != 0 && (a >= 1e6 || a < 1e-3)) std::snprintf(buf, sizeof buf, "%.4g", v);
  else if (a >= 100) std::snprintf(buf, sizeof buf, "%.1f", v);
  else std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// A plot area with linear axes.
struct Plot {
  double width = 760, height = 360, left = 70, right = 20, top = 30, bottom = 50;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  std::ostringstream body;

  double X(double x) const { return left + (x - x0) / (x1 - x0) * (width - left - right); }
  double Y(double y) const { return height - bottom - (y - y0) / (y1 - y0) * (height - top - bottom); }

  static std::vector<double> Ticks(double a, double b, int count) {
    std::vector<double> t;
    double span = b - a;
    if (!(span > 0)) return {a};
    double step = std::pow(10.0, std::floor(std::log10(span / count)));
    for (double m : {1.0, 2.0, 5.0, 10.0}) {
      if (span / (step * m) <= count) { step *= m; break; }
    }
    for (double v = std::ceil(a / step) * step; v <= b + 1e-9 * span; v += step) t.push_back(v);
    return t;
  }

  std::string Svg(const std::string& title, const std::string& xlabel, const std::string& ylabel,
                  bool axes = true) const {
    std::ostringstream s;
    s << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
      << "\" viewBox=\"0 0 " << width << ' ' << height << "\" role=\"img\" aria-label=\""
      << Esc(title) << "\">\n<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n"
      << "<text x=\"" << width / 2 << "\" y=\"18\" text-anchor=\"middle\" font-size=\"14\" "
      << "font-weight=\"bold\">" << Esc(title) << "</text>\n";
    if (axes) {
      s << "<g stroke=\"#444\" stroke-width=\"1\"><line x1=\"" << left << "\" y1=\""
        << height - bottom << "\" x2=\"" << width - right << "\" y2=\"" << height - bottom
        << "\"/><line x1=\"" << left << "\" y1=\"" << top << "\" x2=\"" << left << "\" y2=\""
        << height - bottom << "\"/></g>\n<g font-size=\"11\" fill=\"#333\">\n";
      for (double t : Ticks(x0, x1, 8)) {
        s << "<text x=\"" << X(t) << "\" y=\"" << height - bottom + 15
          << "\" text-anchor=\"middle\">" << Num(t) << "</text>\n";
      }
      for (double t : Ticks(y0, y1, 6)) {
        s << "<text x=\"" << left - 6 << "\" y=\"" << Y(t) + 4 << "\" text-anchor=\"end\">"
          << Num(t) << "</text><line x1=\"" << left << "\" x2=\"" << width - right << "\" y1=\""
          << Y(t) << "\" y2=\"" << Y(t) << "\" stroke=\"#eee\"/>\n";
      }
      s << "<text x=\"" << (left + width - right) / 2 << "\" y=\"" << height - 12
        << "\" text-anchor=\"middle\">" << Esc(xlabel) << "</text>\n"
        << "<text transform=\"translate(16," << (top + height - bottom) / 2
        << ") rotate(-90)\" text-anchor=\"middle\">" << Esc(ylabel) << "</text>\n</g>\n";
    }
    s << body.str() << "</svg>\n";
    return s.str();
  }

  void Message(const std::string& text) {
    body << "<text x=\"" << width / 2 << "\" y=\"" << height / 2
         << "\" text-anchor=\"middle\" font-size=\"13\" fill=\"#777\">" << Esc(text)
         << "</text>\n";
  }
};

std::string Colour(double t) {  // red (0) → yellow → green (1)
  t = std::max(0.0, std::min(1.0, t));
  int r = t < 0.5 ? 220 : static_cast<int>(220 - (t - 0.5) * 2 * 180);
  int g = t < 0.5 ? static_cast<int>(50 + t * 2 * 150) : 200 - static_cast<int>((t - 0.5) * 60);
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", r, g, 60);
  return buf;
}

std::string ConvergencePlot(const ExportContext& ctx) {
  Plot p;
  const auto& h = ctx.solution->history;
  size_t g = h.size() / 4;
  if (g == 0) {
    p.Message("solver '" + ctx.solution->solver + "' recorded no generations (/history empty)");
    return p.Svg("GA convergence", "generation", "F", false);
  }
  // The range covers every best F, and the mean F up to its 90th percentile: early generations
  // with penalised (infeasible) members would otherwise flatten the best-F curve.
  double lo = 1e300, hi = -1e300;
  std::vector<double> means;
  for (size_t i = 0; i < g; ++i) {
    for (int c : {1, 2}) {
      if (std::isfinite(h[4 * i + c])) lo = std::min(lo, h[4 * i + c]);
    }
    if (std::isfinite(h[4 * i + 1])) hi = std::max(hi, h[4 * i + 1]);
    if (std::isfinite(h[4 * i + 2])) means.push_back(h[4 * i + 2]);
  }
  if (!means.empty()) {
    std::sort(means.begin(), means.end());
    hi = std::max(hi, means[static_cast<size_t>(0.9 * (means.size() - 1))]);
  }
  if (!(hi > lo)) { hi = lo + 1; lo -= 1; }
  double pad = 0.05 * (hi - lo);
  p.x0 = h[0];
  p.x1 = std::max(h[4 * (g - 1)], h[0] + 1);
  p.y0 = lo - pad;
  p.y1 = hi + pad;
  for (int c : {2, 1}) {
    p.body << "<polyline fill=\"none\" stroke=\"" << (c == 1 ? "#1f6fd1" : "#e08a1e")
           << "\" stroke-width=\"2\" points=\"";
    for (size_t i = 0; i < g; ++i) {
      if (std::isfinite(h[4 * i + c])) {
        p.body << Fixed(p.X(h[4 * i]), 2) << ','
               << Fixed(p.Y(std::min(h[4 * i + c], p.y1)), 2) << ' ';  // clipped at the top
      }
    }
    p.body << "\"/>\n";
  }
  p.body << "<g font-size=\"12\"><rect x=\"" << p.width - 170 << "\" y=\"36\" width=\"12\" "
         << "height=\"3\" fill=\"#1f6fd1\"/><text x=\"" << p.width - 152 << "\" y=\"41\">best F"
         << "</text><rect x=\"" << p.width - 170 << "\" y=\"52\" width=\"12\" height=\"3\" "
         << "fill=\"#e08a1e\"/><text x=\"" << p.width - 152 << "\" y=\"57\">mean F</text></g>\n";
  return p.Svg("GA convergence (" + ctx.solution->solver + ")", "generation", "fitness F");
}

std::string HistogramPlot(const ExportContext& ctx) {
  Plot p;
  if (!ctx.visibility) {
    p.Message("no visibility.h5 given (--visibility): views per sample unknown");
    return p.Svg("Views per sample", "photos seeing the sample", "samples", false);
  }
  const int cap = 30;
  std::vector<double> bins(cap + 1, 0);
  for (uint32_t v : ctx.photo_views) bins[std::min<uint32_t>(v, cap)] += 1;
  int top = 0;
  for (int i = 0; i <= cap; ++i) if (bins[i] > 0) top = i;
  p.x0 = -0.5;
  p.x1 = top + 0.5;
  p.y0 = 0;
  p.y1 = std::max(1.0, *std::max_element(bins.begin(), bins.end())) * 1.05;
  const long long kappa = ctx.visibility->min_views;
  for (int i = 0; i <= top; ++i) {
    double x = p.X(i - 0.4), w = p.X(i + 0.4) - x;
    p.body << "<rect x=\"" << x << "\" y=\"" << p.Y(bins[i]) << "\" width=\"" << w
           << "\" height=\"" << p.Y(0) - p.Y(bins[i]) << "\" fill=\""
           << (i < kappa ? "#d9534f" : "#4cae4c") << "\"><title>" << i
           << (i == cap ? "+" : "") << " views: " << bins[i] << " samples</title></rect>\n";
  }
  p.body << "<line x1=\"" << p.X(kappa - 0.5) << "\" x2=\"" << p.X(kappa - 0.5) << "\" y1=\""
         << p.top << "\" y2=\"" << p.Y(0) << "\" stroke=\"#333\" stroke-dasharray=\"4 3\"/>"
         << "<text x=\"" << p.X(kappa - 0.5) + 4 << "\" y=\"" << p.top + 12
         << "\" font-size=\"11\">κ = " << kappa << "</text>\n";
  return p.Svg("Views per sample (photos of the solution)", "photos seeing the sample"
               + std::string(top == cap ? " (last bin: 30 or more)" : ""), "samples");
}

std::string CoverageMap(const ExportContext& ctx) {
  Plot p;
  p.width = 760;
  p.height = 640;
  p.left = 20;
  p.right = 20;
  p.top = 30;
  p.bottom = 30;
  const auto& s = *ctx.surface;
  const auto& wps = ctx.flight.waypoints;
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  auto grow = [&](double x, double y) {
    xmin = std::min(xmin, x); xmax = std::max(xmax, x);
    ymin = std::min(ymin, y); ymax = std::max(ymax, y);
  };
  for (size_t i = 0; i < s.num_samples(); ++i) grow(s.points[3 * i], s.points[3 * i + 1]);
  for (const auto& w : wps) grow(w.local[0], w.local[1]);
  if (!(xmax > xmin)) { xmax = xmin + 1; }
  if (!(ymax > ymin)) { ymax = ymin + 1; }
  // Equal scales in x and y: fit the larger span.
  double avail_w = p.width - p.left - p.right, avail_h = p.height - p.top - p.bottom;
  double scale = std::min(avail_w / (xmax - xmin), avail_h / (ymax - ymin));
  double ox = p.left + (avail_w - scale * (xmax - xmin)) / 2;
  double oy = p.top + (avail_h + scale * (ymax - ymin)) / 2;
  auto X = [&](double x) { return ox + (x - xmin) * scale; };
  auto Y = [&](double y) { return oy - (y - ymin) * scale; };
  const bool counts = ctx.visibility != nullptr;
  const double kappa = counts ? static_cast<double>(ctx.visibility->min_views) : 3.0;
  auto colour_of = [&](double views) { return counts ? Colour(views / (2 * kappa)) : std::string("#999"); };
  const size_t m = s.num_samples();
  if (m <= static_cast<size_t>(ctx.options->max_map_points)) {
    // Lowest first so roofs are drawn over walls.
    std::vector<uint32_t> order(m);
    for (uint32_t i = 0; i < m; ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](uint32_t a, uint32_t b) { return s.points[3 * a + 2] < s.points[3 * b + 2]; });
    double r = std::max(1.0, std::min(4.0, 0.5 * s.sample_spacing * scale));
    p.body << "<g stroke=\"none\">\n";
    for (uint32_t i : order) {
      p.body << "<circle cx=\"" << Fixed(X(s.points[3 * i]), 1) << "\" cy=\""
             << Fixed(Y(s.points[3 * i + 1]), 1) << "\" r=\"" << Fixed(r, 1) << "\" fill=\""
             << colour_of(counts ? ctx.photo_views[i] : 0) << "\"/>\n";
    }
    p.body << "</g>\n";
  } else {
    // Too many samples for one element each: a grid of cells coloured by the mean count.
    const int cells = 150;
    double cell = std::max(xmax - xmin, ymax - ymin) / cells;
    std::map<std::pair<int, int>, std::pair<double, int>> grid;
    for (size_t i = 0; i < m; ++i) {
      int cx = static_cast<int>((s.points[3 * i] - xmin) / cell);
      int cy = static_cast<int>((s.points[3 * i + 1] - ymin) / cell);
      auto& g = grid[{cx, cy}];
      g.first += counts ? ctx.photo_views[i] : 0;
      g.second += 1;
    }
    p.body << "<g stroke=\"none\">\n";
    for (const auto& [key, g] : grid) {
      p.body << "<rect x=\"" << Fixed(X(xmin + key.first * cell), 1) << "\" y=\""
             << Fixed(Y(ymin + (key.second + 1) * cell), 1) << "\" width=\""
             << Fixed(cell * scale + 0.3, 1) << "\" height=\"" << Fixed(cell * scale + 0.3, 1)
             << "\" fill=\"" << colour_of(g.first / g.second) << "\"/>\n";
    }
    p.body << "</g>\n";
  }
  p.body << "<polyline fill=\"none\" stroke=\"#1a237e\" stroke-width=\"1.6\" points=\"";
  for (const auto& w : wps) p.body << Fixed(X(w.local[0]), 1) << ',' << Fixed(Y(w.local[1]), 1) << ' ';
  p.body << "\"/>\n";
  for (const auto& w : wps) {
    if (w.photos.empty() && w.kind != WaypointKind::kStart) continue;
    p.body << "<circle cx=\"" << Fixed(X(w.local[0]), 1) << "\" cy=\"" << Fixed(Y(w.local[1]), 1)
           << "\" r=\"" << (w.kind == WaypointKind::kStart ? 6 : 2.5) << "\" fill=\""
           << (w.kind == WaypointKind::kStart ? "#000" : "#1a237e") << "\"/>\n";
  }
  std::string legend = counts ? "colour: photos seeing the sample (red 0, yellow κ, green ≥ 2κ); "
                                "line: flight path, black dot: start"
                              : "no visibility.h5 given: samples grey; line: flight path";
  p.body << "<text x=\"" << p.width / 2 << "\" y=\"" << p.height - 10
         << "\" text-anchor=\"middle\" font-size=\"11\">" << Esc(legend) << "</text>\n";
  return p.Svg("Coverage map (top-down, local x/y)", "", "", false);
}

std::string EnergyPlot(const ExportContext& ctx) {
  Plot p;
  const auto& legs = ctx.flight.legs;
  if (legs.empty()) {
    p.Message("the tour is the start alone: no legs");
    return p.Svg("Energy per leg", "leg", "energy (J)", false);
  }
  double hi = 0;
  for (const auto& l : legs) hi = std::max(hi, l.energy_j);
  p.x0 = -0.5;
  p.x1 = legs.size() - 0.5;
  p.y0 = 0;
  p.y1 = std::max(1.0, hi * 1.05);
  for (size_t i = 0; i < legs.size(); ++i) {
    double x = p.X(i - 0.4), w = std::max(0.5, p.X(i + 0.4) - x);
    p.body << "<rect x=\"" << Fixed(x, 2) << "\" y=\"" << Fixed(p.Y(legs[i].energy_j), 2)
           << "\" width=\"" << Fixed(w, 2) << "\" height=\""
           << Fixed(p.Y(0) - p.Y(legs[i].energy_j), 2) << "\" fill=\""
           << (legs[i].via_count ? "#8e44ad" : "#2980b9") << "\"><title>leg " << i << ": "
           << legs[i].from << " → " << legs[i].to << ", " << Num(legs[i].energy_j) << " J, "
           << Num(legs[i].length_m) << " m" << (legs[i].via_count ? ", closure path" : "")
           << "</title></rect>\n";
  }
  p.body << "<text x=\"" << p.width - 20 << "\" y=\"40\" text-anchor=\"end\" font-size=\"11\">"
         << "blue: direct edge, purple: closure path through intermediate viewpoints</text>\n";
  return p.Svg("Energy per leg", "leg (flight order)", "energy (J)");
}

void Flatten(const nlohmann::json& j, const std::string& prefix,
             std::vector<std::pair<std::string, std::string>>* rows) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    const auto& v = it.value();
    if (prefix.empty() && (it.key() == "inputs" || it.key() == "params" || it.key() == "schema" ||
                           it.key() == "schema_version")) {
      continue;  // in summary.json; too long for the table
    }
    if (v.is_number_float() && (key.find("lat_deg") != std::string::npos ||
                                key.find("lon_deg") != std::string::npos)) {
      rows->push_back({key, Fixed(v.get<double>(), 7)});
      continue;
    }
    if (v.is_object()) {
      Flatten(v, key, rows);
    } else if (v.is_number_float()) {
      rows->push_back({key, Num(v.get<double>())});
    } else if (v.is_string()) {
      rows->push_back({key, v.get<std::string>()});
    } else if (v.is_array() && !v.empty() && v[0].is_string()) {
      std::string list;
      for (const auto& e : v) list += (list.empty() ? "" : ", ") + e.get<std::string>();
      rows->push_back({key, list});
    } else if (v.is_array() && v.size() > 12) {
      rows->push_back({key, std::to_string(v.size()) + " entries"});
    } else {
      rows->push_back({key, v.dump()});
    }
  }
}

}  // namespace

void WriteReportHtml(const ExportContext& ctx, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path + ": cannot create the file");
  out << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      << "<title>viewtour flight report</title>\n<style>\n"
      << "body{font-family:sans-serif;margin:24px;color:#222;max-width:1100px}"
      << "table{border-collapse:collapse;font-size:13px}td{border:1px solid #ddd;padding:3px 8px}"
      << "td:first-child{color:#555}h2{margin-top:28px}.note{color:#a33}svg{display:block;"
      << "margin:8px 0;border:1px solid #eee}\n</style>\n</head>\n<body>\n"
      << "<h1>viewtour flight report</h1>\n";
  if (!ctx.visibility) {
    out << "<p class=\"note\">No visibility.h5 was given (--visibility): the per-sample view "
           "counts, their histogram and the coverage colours are not available.</p>\n";
  }
  if (!ctx.georeferenced) {
    out << "<p class=\"note\">The mesh is local and no geo_origin was given: no geographic "
           "coordinates.</p>\n";
  }
  out << "<h2>Summary</h2>\n<table>\n";
  std::vector<std::pair<std::string, std::string>> rows;
  nlohmann::json ordered = nlohmann::json::object();
  for (const char* k : {"solution", "flight", "counts", "coverage", "georef"}) {
    if (ctx.summary.contains(k)) Flatten(ctx.summary.at(k), k, &rows);
  }
  for (const char* k : {"formats", "files"}) {
    if (ctx.summary.contains(k)) ordered[k] = ctx.summary.at(k);
  }
  Flatten(ordered, "", &rows);
  for (const auto& [k, v] : rows) out << "<tr><td>" << Esc(k) << "</td><td>" << Esc(v) << "</td></tr>\n";
  out << "</table>\n";
  out << "<h2>Convergence</h2>\n" << ConvergencePlot(ctx);
  out << "<h2>Views per sample</h2>\n" << HistogramPlot(ctx);
  out << "<h2>Coverage map</h2>\n" << CoverageMap(ctx);
  out << "<h2>Energy per leg</h2>\n" << EnergyPlot(ctx);
  out << "</body>\n</html>\n";
  out.flush();
  if (!out) throw Error(path + ": write failed");
}

}  // namespace viewtour
