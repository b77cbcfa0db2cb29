// report.html: one self-contained file that opens offline from disk. First a summary in plain
// words (what a survey lead needs: photos, sorties and batteries, time, coverage, takeoff points,
// warnings), then an interactive 3D view of the plan (three.js, bundled into the file: the mesh
// coloured by photos per face, the path coloured by sortie, waypoints with their camera frusta,
// homes), the sorties (table and energy chart against the battery budget), the plots (coverage
// map, views per sample, GA convergence, energy per leg) and every raw figure, folded.
// The viewer's code and style are stages/export/report/{viewer.js,report.css}; the three.js
// bundle is stages/export/report/three.bundle.min.js (docs/export.md, "report.html").
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "common/artifact.h"
#include "common/error.h"
#include "stages/export/writers.h"

namespace viewtour {

namespace report_assets {
extern const char kThreeJs[];
extern const char kViewerJs[];
extern const char kReportCss[];
}  // namespace report_assets

namespace {

// Sortie colours: export's one palette (writers.h), the same in the 3D view (viewer.js reads
// them from the data), the 2D map, the sorties chart, KML and scene.ply.
std::string SortieColour(int k) { return SortieColourHex(static_cast<size_t>(std::max(0, k))); }

// The mesh shown in the 3D view has at most this many triangles (vertex clustering above it).
constexpr size_t kMaxDisplayFaces = 35000;
// Above this many photos the frusta layer starts switched off.
constexpr size_t kFrustaShown = 400;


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
  bool integer_x = false;  // x ticks at whole numbers only (a category axis: sortie 1, 2, ...)
  std::ostringstream body;

  double X(double x) const { return left + (x - x0) / (x1 - x0) * (width - left - right); }
  double Y(double y) const { return height - bottom - (y - y0) / (y1 - y0) * (height - top - bottom); }

  static std::vector<double> Ticks(double a, double b, int count) {
    std::vector<double> t;
    double span = b - a;
    // A span at the limit of double resolution (a few ulps of a or b) has no readable ticks,
    // and `v += step` would not advance v: one tick.
    if (!(span > 1e-12 * std::max(std::fabs(a), std::fabs(b)))) return {a};
    double step = std::pow(10.0, std::floor(std::log10(span / count)));
    for (double m : {1.0, 2.0, 5.0, 10.0}) {
      if (span / (step * m) <= count) { step *= m; break; }
    }
    // Ticks k * step by an integer k (no accumulated sums), at most 2 * count + 2 of them.
    const double k0 = std::ceil(a / step), k1 = std::floor((b + 1e-9 * span) / step);
    for (double k = k0; k <= k1 && t.size() < static_cast<size_t>(2 * count + 2); k += 1) t.push_back(k * step);
    if (t.empty()) t.push_back(a);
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
        if (integer_x && std::fabs(t - std::round(t)) > 1e-9) continue;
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
  // Flat (or flat to within rounding: the mean of equal F values need not be exactly F): a
  // range of ±1 around it, or the axis would stretch a few ulps over the plot.
  if (!(hi - lo > 1e-9 * std::max(std::fabs(lo), std::fabs(hi)))) { hi = std::max(hi, lo) + 1; lo -= 1; }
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

std::string CoverageMap(const ExportContext& ctx, const std::vector<int>& wp_sortie) {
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
  // The path, one polyline per run of waypoints of the same sortie, in the sortie's colour (as
  // in the 3D view and the sorties chart); the leg into a sortie's first waypoint is its own.
  for (size_t i = 0; i + 1 < wps.size();) {
    size_t j = i + 1;
    while (j + 1 < wps.size() && wp_sortie[j + 1] == wp_sortie[i + 1]) ++j;
    p.body << "<polyline fill=\"none\" stroke=\"" << SortieColour(wp_sortie[i + 1])
           << "\" stroke-width=\"1.6\" points=\"";
    for (size_t k = i; k <= j; ++k) {
      p.body << Fixed(X(wps[k].local[0]), 1) << ',' << Fixed(Y(wps[k].local[1]), 1) << ' ';
    }
    p.body << "\"/>\n";
    i = j;
  }
  for (size_t i = 0; i < wps.size(); ++i) {
    const auto& w = wps[i];
    if (w.photos.empty() && w.kind != WaypointKind::kStart) continue;
    p.body << "<circle cx=\"" << Fixed(X(w.local[0]), 1) << "\" cy=\"" << Fixed(Y(w.local[1]), 1)
           << "\" r=\"" << (w.kind == WaypointKind::kStart ? 6 : 2.5) << "\" fill=\""
           << (w.kind == WaypointKind::kStart ? "#000" : SortieColour(wp_sortie[i])) << "\"/>\n";
  }
  std::string legend = counts ? "colour: photos seeing the sample (red 0, yellow κ, green ≥ 2κ); "
                                "line: flight path in the sortie's colour, black dot: start"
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


// ---------------------------------------------------------------------------------------------
// Plain-words helpers

std::string Thousands(long long v) {
  std::string s = std::to_string(v < 0 ? -v : v), r;
  for (size_t i = 0; i < s.size(); ++i) {
    if (i > 0 && (s.size() - i) % 3 == 0) r += ',';
    r += s[i];
  }
  return (v < 0 ? "-" : "") + r;
}

std::string Duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "–";
  long long s = std::llround(seconds);
  char buf[64];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%lld h %02lld min", s / 3600, (s % 3600) / 60);
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%lld min %02lld s", s / 60, s % 60);
  else std::snprintf(buf, sizeof buf, "%lld s", s);
  return buf;
}

std::string Distance(double m) {
  return m >= 1000 ? Fixed(m / 1000.0, 2) + " km" : Fixed(m, 0) + " m";
}

std::string Percent(double share) { return Fixed(100.0 * share, share < 0.001 && share > 0 ? 2 : 1) + " %"; }

std::string LatLon(double lat, double lon) {
  return Fixed(std::fabs(lat), 6) + "° " + (lat >= 0 ? "N" : "S") + ", " + Fixed(std::fabs(lon), 6) +
         "° " + (lon >= 0 ? "E" : "W");
}

// A number from the first of `keys` that `o` holds as a number, else `fallback`.
double Pick(const nlohmann::json& o, std::initializer_list<const char*> keys, double fallback) {
  if (!o.is_object()) return fallback;
  for (const char* k : keys) {
    if (o.contains(k) && o.at(k).is_number()) return o.at(k).get<double>();
  }
  return fallback;
}

std::string Base64(const void* data, size_t n) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* b = static_cast<const unsigned char*>(data);
  std::string r;
  r.reserve((n + 2) / 3 * 4);
  for (size_t i = 0; i < n; i += 3) {
    unsigned v = b[i] << 16;
    if (i + 1 < n) v |= b[i + 1] << 8;
    if (i + 2 < n) v |= b[i + 2];
    r += t[(v >> 18) & 63];
    r += t[(v >> 12) & 63];
    r += i + 1 < n ? t[(v >> 6) & 63] : '=';
    r += i + 2 < n ? t[v & 63] : '=';
  }
  return r;
}
template <typename T>
std::string Base64(const std::vector<T>& v) { return Base64(v.data(), v.size() * sizeof(T)); }

double R2(double v) { return std::round(v * 100.0) / 100.0; }  // cm / 0.01° in the viewer data

// The header params/inputs of an input artifact, or empty objects when it cannot be read.
struct Headers {
  nlohmann::json surface_inputs = nlohmann::json::array();
  nlohmann::json viewpoints_params = nlohmann::json::object();
  nlohmann::json solution_params = nlohmann::json::object();
};
Headers ReadHeaders(const ExportContext& ctx) {
  Headers h;
  if (!ctx.inputs) return h;
  auto read = [](const std::string& path, const char* schema, bool inputs) {
    try {
      ArtifactReader r(path, schema, 1 << 20);  // versions were checked by the stage already
      return inputs ? r.inputs() : r.params();
    } catch (const std::exception&) {
      return inputs ? nlohmann::json::array() : nlohmann::json::object();
    }
  };
  h.surface_inputs = read(ctx.inputs->surface, "surface", true);
  h.viewpoints_params = read(ctx.inputs->viewpoints, "viewpoints", false);
  h.solution_params = read(ctx.inputs->solution, "solution", false);
  return h;
}

// ---------------------------------------------------------------------------------------------
// Sorties

struct SortieInfo {
  uint32_t home = 0;        // viewpoint
  double energy_j = 0;
  double length_m = 0;
  double time_s = 0;
  size_t photos = 0, stops = 0;
  bool has_latlon = false;
  double lat = 0, lon = 0;
};

struct SortiePlan {
  std::vector<int> wp_sortie;  // sortie of every waypoint
  std::vector<SortieInfo> sorties;
  double budget_j = 0;         // energy budget B per sortie (usable part of one battery)
  bool planned = false;        // the solution was planned in sorties (a battery budget)
};

// The sorties of the flight (stage export's, flight.h), with the figures of summary.json's
// `sorties` list (energy with hover, flight time, takeoff lat/lon) where it has them.
SortiePlan BuildSorties(const ExportContext& ctx) {
  const auto& fl = ctx.flight;
  const nlohmann::json& flight = ctx.summary.value("flight", nlohmann::json::object());
  SortiePlan plan;
  for (const auto& w : fl.waypoints) plan.wp_sortie.push_back(w.sortie);
  plan.planned = ctx.solution->battery_budget_j > 0;
  plan.budget_j = Pick(flight, {"budget_j"}, ctx.solution->battery_budget_j);
  const double speed = Pick(flight, {"cruise_speed_m_s", "speed_m_s"}, ctx.options->drone.cruise_speed_m_s);
  const double photo_s = Pick(flight, {"photo_time_s"}, ctx.options->drone.photo_time_s);
  const nlohmann::json listed = ctx.summary.contains("sorties") ? ctx.summary.at("sorties")
                                                                : nlohmann::json::array();
  for (size_t k = 0; k < fl.sorties.size(); ++k) {
    const FlightSortie& f = fl.sorties[k];
    SortieInfo s;
    s.home = f.home;
    s.length_m = f.path_length_m;
    s.photos = f.photos;
    s.stops = f.stops;
    s.energy_j = f.energy_j;
    s.time_s = f.path_length_m / speed + static_cast<double>(f.photos) * photo_s;
    if (ctx.georeferenced) {
      s.has_latlon = true;
      s.lat = f.takeoff_lat_deg;
      s.lon = f.takeoff_lon_deg;
    }
    if (listed.is_array() && listed.size() == fl.sorties.size() && listed[k].is_object()) {
      const auto& e = listed[k];
      s.energy_j = Pick(e, {"energy_j"}, s.energy_j);
      s.time_s = Pick(e, {"flight_time_s"}, s.time_s);
      s.length_m = Pick(e, {"length_m"}, s.length_m);
      double lat = Pick(e, {"home_lat_deg"}, NAN), lon = Pick(e, {"home_lon_deg"}, NAN);
      if (std::isfinite(lat) && std::isfinite(lon)) { s.has_latlon = true; s.lat = lat; s.lon = lon; }
    }
    plan.sorties.push_back(s);
  }
  if (plan.sorties.empty()) plan.sorties.emplace_back();
  return plan;
}

std::string SortiesChart(const SortiePlan& plan) {
  Plot p;
  p.height = 300;
  const auto& ss = plan.sorties;
  double hi = plan.budget_j;
  for (const auto& s : ss) hi = std::max(hi, s.energy_j);
  p.x0 = 0.5;
  p.x1 = ss.size() + 0.5;
  p.integer_x = true;
  p.y0 = 0;
  p.y1 = std::max(1.0, hi * 1.1) / 3600.0;
  for (size_t k = 0; k < ss.size(); ++k) {
    const double wh = ss[k].energy_j / 3600.0;
    double x = p.X(k + 1 - 0.35), w = std::max(1.0, p.X(k + 1 + 0.35) - x);
    p.body << "<rect class=\"sortie-bar\" x=\"" << Fixed(x, 2) << "\" y=\"" << Fixed(p.Y(wh), 2)
           << "\" width=\"" << Fixed(w, 2) << "\" height=\"" << Fixed(p.Y(0) - p.Y(wh), 2)
           << "\" fill=\"" << SortieColour(static_cast<int>(k)) << "\"><title>sortie " << k + 1
           << ": " << Num(wh) << " Wh</title></rect>\n";
  }
  if (plan.budget_j > 0) {
    const double b = plan.budget_j / 3600.0;
    p.body << "<line x1=\"" << p.left << "\" x2=\"" << p.width - p.right << "\" y1=\""
           << Fixed(p.Y(b), 2) << "\" y2=\"" << Fixed(p.Y(b), 2)
           << "\" stroke=\"#c0392b\" stroke-width=\"1.5\" stroke-dasharray=\"6 4\"/>"
           << "<text x=\"" << p.width - p.right - 4 << "\" y=\"" << Fixed(p.Y(b) - 5, 2)
           << "\" text-anchor=\"end\" font-size=\"11\" fill=\"#c0392b\" paint-order=\"stroke\" "
           << "stroke=\"#fff\" stroke-width=\"3\">battery budget B = "
           << Num(b) << " Wh</text>\n";
  }
  return p.Svg("Energy per sortie", "sortie", "energy (Wh)");
}

// ---------------------------------------------------------------------------------------------
// The mesh for the 3D view

struct DisplayMesh {
  std::vector<double> vertices;   // V' by 3
  std::vector<uint32_t> faces;    // F' by 3
  std::vector<uint8_t> views;     // F': mean photos per sample of the face, 255 = no samples
  size_t original_faces = 0;
  double cell_m = 0;              // vertex-clustering cell (0 = the mesh as it is)
  bool ground_only = false;       // only ground triangles were simplified
};

// Photos per face: the mean of the solution's photos seeing each of its samples. Above
// kMaxDisplayFaces the mesh is simplified by vertex clustering on a grid whose cell grows by 25 %
// until few enough triangles remain (each cluster at the mean of its vertices; triangles that
// collapse are dropped, duplicates merged, their samples pooled).
DisplayMesh BuildDisplayMesh(const ExportContext& ctx) {
  const auto& s = *ctx.surface;
  const size_t nv = s.num_vertices(), nf = s.num_faces();
  DisplayMesh d;
  d.original_faces = nf;
  std::vector<double> face_sum(nf, 0);
  std::vector<uint32_t> face_count(nf, 0);
  for (size_t l = 0; l < s.num_samples(); ++l) {
    const uint32_t f = s.sample_face.size() > l ? s.sample_face[l] : UINT32_MAX;
    if (f >= nf) continue;
    face_count[f]++;
    face_sum[f] += ctx.visibility ? ctx.photo_views[l] : 0;
  }
  std::vector<uint32_t> cluster(nv);
  std::iota(cluster.begin(), cluster.end(), 0);
  std::vector<std::array<uint32_t, 3>> out_faces;
  // Per output face, the sums over the original faces it stands for (in face order).
  std::vector<double> out_sum;
  std::vector<uint32_t> out_count;
  struct TripleHash {
    size_t operator()(const std::array<uint32_t, 3>& k) const {
      uint64_t h = (uint64_t{k[0]} << 32 | k[1]) * 0x9E3779B97F4A7C15ull ^ (uint64_t{k[2]} + 0x632BE59BD9B4E019ull);
      h ^= h >> 29;
      return static_cast<size_t>(h * 0xBF58476D1CE4E5B9ull);
    }
  };
  // Output faces in order of their first original face (a hash map: only the order of first
  // insertion matters, which is the faces' order).
  auto collect = [&](size_t clusters) {
    out_faces.clear();
    out_sum.clear();
    out_count.clear();
    std::unordered_map<std::array<uint32_t, 3>, uint32_t, TripleHash> seen;
    seen.reserve(std::min<size_t>(nf, 4 * kMaxDisplayFaces + clusters / 2));
    for (size_t f = 0; f < nf; ++f) {
      std::array<uint32_t, 3> c = {cluster[s.faces[3 * f]], cluster[s.faces[3 * f + 1]],
                                   cluster[s.faces[3 * f + 2]]};
      if (c[0] == c[1] || c[1] == c[2] || c[0] == c[2]) continue;
      if (c[0] >= clusters || c[1] >= clusters || c[2] >= clusters) continue;
      std::array<uint32_t, 3> key = c;
      std::sort(key.begin(), key.end());
      auto [it, fresh] = seen.emplace(key, static_cast<uint32_t>(out_faces.size()));
      if (fresh) { out_faces.push_back(c); out_sum.push_back(0); out_count.push_back(0); }
      out_sum[it->second] += face_sum[f];
      out_count[it->second] += face_count[f];
    }
  };
  size_t clusters = nv;
  collect(clusters);
  if (nf > kMaxDisplayFaces && nv > 0) {
    double lo[3] = {1e300, 1e300, 1e300}, area = 0;
    for (size_t i = 0; i < nv; ++i) {
      for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], s.vertices[3 * i + c]);
    }
    for (size_t f = 0; f < nf; ++f) {
      const double* a = &s.vertices[3 * s.faces[3 * f]];
      const double* b = &s.vertices[3 * s.faces[3 * f + 1]];
      const double* c = &s.vertices[3 * s.faces[3 * f + 2]];
      double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      double x = u[1] * v[2] - u[2] * v[1], y = u[2] * v[0] - u[0] * v[2], z = u[0] * v[1] - u[1] * v[0];
      area += 0.5 * std::sqrt(x * x + y * y + z * z);
    }
    // Ground first: vertices of non-ground triangles stay while only the terrain is clustered
    // (it is context, grey, and usually the finer part of a city tile); then everything.
    std::vector<uint8_t> keep(nv, 0);
    bool any_ground = false;
    for (size_t f = 0; f < nf; ++f) {
      const bool ground = f < s.face_ground.size() && s.face_ground[f];
      any_ground = any_ground || ground;
      if (!ground) for (int k = 0; k < 3; ++k) keep[s.faces[3 * f + k]] = 1;
    }
    // Clustering the ground alone cannot go below the distinct non-ground triangles (their
    // vertices stay): when those are too many already, go straight to clustering everything
    // (the result is the same; a dense soup spent 40 passes over all its faces there).
    if (any_ground) {
      std::unordered_set<std::array<uint32_t, 3>, TripleHash> solid;
      for (size_t f = 0; f < nf && solid.size() <= kMaxDisplayFaces; ++f) {
        if (f < s.face_ground.size() && s.face_ground[f]) continue;
        std::array<uint32_t, 3> key = {s.faces[3 * f], s.faces[3 * f + 1], s.faces[3 * f + 2]};
        if (key[0] == key[1] || key[1] == key[2] || key[0] == key[2]) continue;
        std::sort(key.begin(), key.end());
        solid.insert(key);
      }
      if (solid.size() > kMaxDisplayFaces) any_ground = false;
    }
    for (int phase = any_ground ? 0 : 1; phase < 2 && out_faces.size() > kMaxDisplayFaces; ++phase) {
      double cell = std::max(0.05, 0.5 * std::sqrt(area / kMaxDisplayFaces));
      for (int iter = 0; iter < 40 && out_faces.size() > kMaxDisplayFaces; ++iter, cell *= 1.25) {
        std::unordered_map<uint64_t, uint32_t> ids;
        for (size_t i = 0; i < nv; ++i) {
          uint64_t key = 0;
          if (phase == 0 && keep[i]) {
            key = (uint64_t{1} << 63) | i;  // a cluster of its own
          } else {
            for (int c = 0; c < 3; ++c) {
              key = key * 2097152 + static_cast<uint64_t>(std::floor((s.vertices[3 * i + c] - lo[c]) / cell)) % 2097152;
            }
          }
          cluster[i] = ids.emplace(key, static_cast<uint32_t>(ids.size())).first->second;
        }
        clusters = ids.size();
        collect(clusters);
        d.cell_m = cell;
        d.ground_only = phase == 0;
      }
    }
  }
  // Positions: each cluster at the mean of its vertices (the vertices themselves when unclustered).
  std::vector<double> sum(3 * clusters, 0);
  std::vector<uint32_t> n(clusters, 0);
  for (size_t i = 0; i < nv; ++i) {
    for (int c = 0; c < 3; ++c) sum[3 * cluster[i] + c] += s.vertices[3 * i + c];
    n[cluster[i]]++;
  }
  // Only clusters some face uses, renumbered in order of first use.
  std::vector<uint32_t> renum(clusters, UINT32_MAX);
  for (size_t f = 0; f < out_faces.size(); ++f) {
    for (uint32_t c : out_faces[f]) {
      if (renum[c] == UINT32_MAX) {
        renum[c] = static_cast<uint32_t>(d.vertices.size() / 3);
        for (int k = 0; k < 3; ++k) d.vertices.push_back(sum[3 * c + k] / n[c]);
      }
      d.faces.push_back(renum[c]);
    }
    const double fs = out_sum[f];
    const uint32_t fc = out_count[f];
    d.views.push_back(fc == 0 || !ctx.visibility
                          ? 255
                          : static_cast<uint8_t>(std::min(254.0, std::round(fs / fc))));
  }
  return d;
}

// Connected parts of the non-ground mesh (triangles sharing a vertex): the buildings.
size_t CountBuildings(const SurfaceData& s) {
  std::vector<uint32_t> parent(s.num_vertices());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) { parent[x] = parent[parent[x]]; x = parent[x]; }
    return x;
  };
  std::vector<uint8_t> used(s.num_vertices(), 0);
  for (size_t f = 0; f < s.num_faces(); ++f) {
    if (f < s.face_ground.size() && s.face_ground[f]) continue;
    uint32_t a = find(s.faces[3 * f]);
    for (int k = 0; k < 3; ++k) {
      used[s.faces[3 * f + k]] = 1;
      uint32_t b = find(s.faces[3 * f + k]);
      if (a != b) parent[b] = a;
    }
  }
  size_t parts = 0;
  for (size_t i = 0; i < parent.size(); ++i) parts += used[i] && find(static_cast<uint32_t>(i)) == i;
  return parts;
}

// ---------------------------------------------------------------------------------------------
// The data the viewer reads (JSON in a <script type="application/json">)

nlohmann::json SceneData(const ExportContext& ctx, const SortiePlan& plan, const DisplayMesh& mesh,
                         double d_view) {
  using nlohmann::json;
  const auto& vp = *ctx.viewpoints;
  const auto& wps = ctx.flight.waypoints;
  json j;
  // Mesh: positions quantised to 16 bits over the bounding box, indices 16 or 32 bits.
  double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
  const size_t nv = mesh.vertices.size() / 3;
  if (nv > 0) {
    for (int c = 0; c < 3; ++c) { lo[c] = 1e300; hi[c] = -1e300; }
    for (size_t i = 0; i < nv; ++i) {
      for (int c = 0; c < 3; ++c) {
        lo[c] = std::min(lo[c], mesh.vertices[3 * i + c]);
        hi[c] = std::max(hi[c], mesh.vertices[3 * i + c]);
      }
    }
  }
  std::vector<uint16_t> q(3 * nv);
  json step = json::array(), origin = json::array();
  for (int c = 0; c < 3; ++c) {
    const double st = hi[c] > lo[c] ? (hi[c] - lo[c]) / 65535.0 : 1.0;
    step.push_back(st);
    origin.push_back(lo[c]);
    for (size_t i = 0; i < nv; ++i) {
      q[3 * i + c] = static_cast<uint16_t>(std::lround((mesh.vertices[3 * i + c] - lo[c]) / st));
    }
  }
  json m = {{"origin", origin}, {"step", step}, {"vertex_count", nv},
            {"face_count", mesh.faces.size() / 3}, {"original_face_count", mesh.original_faces},
            {"cell_m", R2(mesh.cell_m)}, {"positions", Base64(q)}, {"views", Base64(mesh.views)}};
  if (nv <= 65535) {
    std::vector<uint16_t> f16(mesh.faces.begin(), mesh.faces.end());
    m["index_bits"] = 16;
    m["indices"] = Base64(f16);
  } else {
    m["index_bits"] = 32;
    m["indices"] = Base64(mesh.faces);
  }
  j["mesh"] = m;
  json xyz = json::array(), kind = json::array(), sortie = json::array(), view = json::array(),
       lat = json::array(), lon = json::array(), height = json::array(), ptr = json::array({0});
  json seq = json::array(), heading = json::array(), pitch = json::array(), yaw = json::array(),
       dir = json::array(), dindex = json::array();
  for (size_t i = 0; i < wps.size(); ++i) {
    const auto& w = wps[i];
    for (int c = 0; c < 3; ++c) xyz.push_back(R2(w.local[c]));
    kind.push_back(WaypointKindName(w.kind));
    sortie.push_back(plan.wp_sortie[i]);
    view.push_back(w.viewpoint);
    lat.push_back(ctx.georeferenced ? std::round(w.lat_deg * 1e7) / 1e7 : 0.0);
    lon.push_back(ctx.georeferenced ? std::round(w.lon_deg * 1e7) / 1e7 : 0.0);
    height.push_back(R2(w.height_rel_m));
    for (const auto& p : w.photos) {
      seq.push_back(p.sequence);
      heading.push_back(R2(p.heading_deg));
      pitch.push_back(R2(p.pitch_deg));
      yaw.push_back(R2(p.yaw_deg));
      dindex.push_back(p.direction);
      for (int c = 0; c < 3; ++c) dir.push_back(std::round(vp.directions[3 * p.direction + c] * 1e4) / 1e4);
    }
    ptr.push_back(seq.size());
  }
  j["waypoints"] = {{"xyz", xyz}, {"kind", kind}, {"sortie", sortie}, {"viewpoint", view},
                    {"lat", lat}, {"lon", lon}, {"height", height}, {"photo_ptr", ptr}};
  j["photos"] = {{"sequence", seq}, {"heading", heading}, {"pitch", pitch}, {"yaw", yaw},
                 {"direction", dindex}, {"axis", dir}};
  json homes = json::array();
  std::map<uint32_t, json> by_home;
  for (size_t k = 0; k < plan.sorties.size(); ++k) {
    const auto& s = plan.sorties[k];
    json& h = by_home[s.home];
    if (h.is_null()) {
      const double* p = &vp.positions[3 * s.home];
      h = {{"viewpoint", s.home}, {"xyz", {R2(p[0]), R2(p[1]), R2(p[2])}}, {"sorties", json::array()}};
      if (k < ctx.flight.sorties.size()) {
        const auto& t = ctx.flight.sorties[k].takeoff;
        h["takeoff"] = {R2(t[0]), R2(t[1]), R2(t[2])};
      }
      if (s.has_latlon) h["latlon"] = {s.lat, s.lon};
    }
    h["sorties"].push_back(k);
  }
  for (auto& [v, h] : by_home) homes.push_back(h);
  j["homes"] = homes;
  json colours = json::array();
  for (size_t k = 0; k < std::max<size_t>(1, plan.sorties.size()); ++k) colours.push_back(SortieColour(static_cast<int>(k)));
  j["sortie_colours"] = colours;
  const double pi = 3.14159265358979323846;
  j["camera"] = {{"tan_h", std::tan(vp.camera.hfov_deg() * pi / 360.0)},
                 {"tan_v", std::tan(vp.camera.vfov_deg() * pi / 360.0)},
                 // Frusta at a depth that reads at the scene's scale (scene.ply uses frustum_m).
                 {"frustum_m", R2(std::max(ctx.options->frustum_m, 0.3 * d_view))}};
  j["kappa"] = ctx.visibility ? ctx.visibility->min_views : 0;
  j["georeferenced"] = ctx.georeferenced;
  return j;
}

// ---------------------------------------------------------------------------------------------
// The first screen

struct Fact { std::string label, text; };

// The "Not observable" words when viewpoints.h5 classifies every sample (UnseenReason): one
// phrase per reason, largest count first (ties in enum order), with its count and share of all
// samples. Figures the viewpoints stage recorded (safety distance, altitude band) are named when
// its stats hold them.
std::string UnobservableWhy(const ExportContext& ctx, const std::vector<size_t>& by, size_t m) {
  const auto& st = ctx.viewpoints->stats;
  auto stat = [&](const char* key) { return st.count(key) ? st.at(key) : -1.0; };
  const double safety = stat("safety_distance"), lo = stat("min_altitude"), hi = stat("max_altitude");
  auto metres = [](double v) { return v == std::round(v) ? Fixed(v, 0) : Num(v); };
  const std::string clearance = safety > 0 ? "the " + metres(safety) + " m safety clearance" : "the safety clearance";
  const std::string below = lo > 0 ? "below the minimum flight altitude (" + metres(lo) + " m)" : "below the minimum flight altitude";
  const std::string above = hi > 0 ? "above the maximum (" + metres(hi) + " m)" : "above the maximum";
  auto phrase = [&](UnseenReason r) -> std::string {
    switch (r) {
      case UnseenReason::kObserved:
        return "counted observable by the viewpoints stage but under κ poses here (visibility run with other "
               "options than the defaults, or a sample within millimetres of another face, where the "
               "rounding of a ray decides)";
      case UnseenReason::kGround:
        return "on the ground (not a target of the viewpoints stage's coverage repair)";
      case UnseenReason::kHiddenBlocked:
        return "hidden (no drone position in the camera-distance window and altitude band, keeping " + clearance +
               ", has a free line of sight: the mesh within about 10 m all round — narrow gaps, yards, "
               "recesses, walls facing a close neighbour)";
      case UnseenReason::kHiddenBand:
        return "seen only from " + below + " or " + above + " (e.g. a wall base in a gap, seen only from low)";
      case UnseenReason::kHiddenEnclosed:
        return "with clear space only inside a closed part of the mesh (a roofed court no drone can enter)";
      case UnseenReason::kHiddenUnclear:
        return "whose every line of sight passes within the safety distance of the mesh all along the window";
      case UnseenReason::kNotFramed:
        return "seen only looking up: free drone positions exist, but none of the planned camera directions "
               "(pitch_deg) frames them (an upward pitch within the gimbal's range would)";
      case UnseenReason::kSliver:
        return "seen only through a narrow sliver (every free position the search found was added, still "
               "fewer than κ poses)";
      case UnseenReason::kSpacing:
        return "whose free positions each lie within 1 m of a viewpoint already placed";
      case UnseenReason::kCap:
        return "left when the max_viewpoints cap stopped the coverage repair";
      case UnseenReason::kOther:
        break;
    }
    return "for other reasons (e.g. no usable normal)";
  };
  std::vector<int> order;
  for (int r = 0; r < kUnseenReasons && r < static_cast<int>(by.size()); ++r)
    if (by[r] > 0) order.push_back(r);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return by[a] > by[b]; });
  const double md = std::max<size_t>(1, m);
  std::string text;
  for (size_t i = 0; i < order.size(); ++i) {
    const size_t c = by[order[i]];
    text += (i ? "; " : "") + Thousands(static_cast<long long>(c)) + " (" + Percent(c / md) + ") " +
            phrase(static_cast<UnseenReason>(order[i]));
  }
  return text;
}

std::string PlainSummary(const ExportContext& ctx, const SortiePlan& plan, const Headers& hdr,
                         double d_view, std::vector<std::string>* warnings) {
  const auto& s = *ctx.surface;
  const auto& sol = *ctx.solution;
  const auto& vp = *ctx.viewpoints;
  const auto& opt = *ctx.options;
  const auto& fl = ctx.flight;
  std::vector<Fact> facts;

  // Dataset and area.
  std::string mesh_name;
  for (const auto& e : hdr.surface_inputs) {
    if (e.is_object() && e.value("role", "") == "mesh") mesh_name = e.value("file", "");
  }
  double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
  for (size_t i = 0; i < s.num_vertices(); ++i) {
    for (int c = 0; c < 2; ++c) {
      lo[c] = std::min(lo[c], s.vertices[3 * i + c]);
      hi[c] = std::max(hi[c], s.vertices[3 * i + c]);
    }
  }
  const size_t buildings = CountBuildings(s);
  std::string area = s.num_vertices() ? Fixed(hi[0] - lo[0], 0) + " × " + Fixed(hi[1] - lo[1], 0) + " m"
                                      : "empty mesh";
  std::string parts = Thousands(buildings) + (buildings == 1 ? " building" : " buildings") +
                      " (separate parts of the mesh above the ground)";
  if (s.stats.count("city_objects_used")) {
    parts = Thousands(std::llround(s.stats.at("city_objects_used"))) + " CityJSON objects (" +
            Thousands(buildings) + " separate parts above the ground)";
  }
  facts.push_back({"Dataset", (mesh_name.empty() ? std::string("the mesh") : "<b>" + Esc(mesh_name) + "</b>") +
                                  ": " + area + ", " + parts + ", " + Thousands(s.num_faces()) +
                                  " triangles" +
                                  (!s.crs.empty() ? ", " + Esc(s.crs)
                                   : ctx.georeferenced ? ", local coordinates placed by geo_origin"
                                                       : ", local coordinates") + "."});
  // Image quality.
  if (d_view > 0 && vp.camera.focal_mm > 0 && vp.camera.image_width > 0) {
    const double gsd_cm = 100.0 * d_view * vp.camera.sensor_width_mm /
                          (vp.camera.focal_mm * static_cast<double>(vp.camera.image_width));
    facts.push_back({"Image detail", "about " + Fixed(gsd_cm, 2) + " cm per pixel (GSD) at the planned " +
                                         Fixed(d_view, 0) + " m camera distance; " +
                                         Fixed(vp.camera.image_width * vp.camera.image_height / 1e6, 0) +
                                         " MP camera, " + Num(vp.camera.focal_mm) + " mm lens."});
  }
  // Photos.
  size_t stops = 0;
  for (const auto& w : fl.waypoints) stops += !w.photos.empty();
  facts.push_back({"Photos", "<b>" + Thousands(fl.num_photos) + " photos</b> taken at " + Thousands(stops) +
                                 " hover stops (" + Thousands(fl.waypoints.size()) + " waypoints in all)."});
  // Sorties and batteries.
  const size_t sorties = plan.sorties.size();
  const nlohmann::json& flight = ctx.summary.value("flight", nlohmann::json::object());
  const std::string profile = flight.value("profile", hdr.solution_params.value("profile", std::string()));
  const double battery_wh = Pick(flight, {"battery_wh"}, opt.drone.battery_wh);
  const double reserve = Pick(flight, {"battery_reserve"}, opt.drone.battery_reserve);
  const long long batteries_needed =
      static_cast<long long>(Pick(flight, {"batteries"}, static_cast<double>(sorties)));
  std::string drone = (profile.empty() ? std::string("drone") : "drone profile <b>" + Esc(profile) + "</b>") +
                      ": " + Num(battery_wh) + " Wh battery, " + Fixed(100 * reserve, 0) +
                      " % kept in reserve" +
                      (plan.budget_j <= 0 ? std::string()
                       : std::fabs(plan.budget_j - battery_wh * 3600.0 * (1 - reserve)) <= 1e-6 * plan.budget_j
                           ? ", so " + Num(plan.budget_j / 3600.0) + " Wh per sortie"
                           : "; planned with " + Num(plan.budget_j / 3600.0) + " Wh per sortie");
  facts.push_back({"Flights", "<b>" + std::to_string(sorties) + (sorties == 1 ? " sortie" : " sorties") +
                                  "</b>, " + std::to_string(batteries_needed) +
                                  (batteries_needed == 1 ? " battery" : " batteries") + " (" + drone + ")."});
  // Time and distance.
  double total_s = 0, total_m = 0;
  for (const auto& so : plan.sorties) { total_s += so.time_s; total_m += so.length_m; }
  std::string per;
  if (sorties > 1) {
    per = "; per sortie ";
    for (size_t k = 0; k < sorties; ++k) per += (k ? ", " : "") + Duration(plan.sorties[k].time_s);
  }
  facts.push_back({"Flight time", "<b>" + Duration(total_s) + "</b> in the air" + per + " (" +
                                      Num(Pick(flight, {"cruise_speed_m_s", "speed_m_s"}, opt.drone.cruise_speed_m_s)) +
                                      " m/s cruise, " + Num(Pick(flight, {"photo_time_s"}, opt.drone.photo_time_s)) +
                                      " s per photo)."});
  facts.push_back({"Distance", Distance(total_m) + " flown; highest waypoint " +
                                   Fixed(ctx.summary.value("flight", nlohmann::json::object()).value("max_height_above_takeoff_m", 0.0), 0) +
                                   " m above the takeoff point."});
  // Coverage.
  if (ctx.visibility) {
    const auto& vis = *ctx.visibility;
    const uint32_t kappa = static_cast<uint32_t>(vis.min_views);
    const size_t m = ctx.photo_views.size();
    // Poses of the viewpoints the graph kept, per sample: a sample seen by κ candidate poses
    // but fewer kept ones is excluded by optimize (SPEC 2.5), not missed by the plan.
    std::vector<uint32_t> kept_views;
    if (ctx.graph && std::find(ctx.graph->kept.begin(), ctx.graph->kept.end(), 0) != ctx.graph->kept.end()) {
      kept_views.assign(m, 0);
      const size_t dirs = ctx.viewpoints->num_directions();
      for (size_t k = 0; k < ctx.graph->kept.size(); ++k) {
        if (!ctx.graph->kept[k]) continue;
        for (size_t pose = k * dirs; pose < (k + 1) * dirs && pose + 1 < vis.pose_ptr.size(); ++pose) {
          for (uint64_t e = vis.pose_ptr[pose]; e < vis.pose_ptr[pose + 1]; ++e) kept_views[vis.sample[e]]++;
        }
      }
    }
    size_t enough = 0, none = 0, few = 0, missed = 0, dropped = 0;
    for (size_t l = 0; l < m; ++l) {
      if (ctx.photo_views[l] >= kappa) ++enough;
      if (!vis.constrained[l]) {
        if (vis.view_count[l] == 0) ++none; else ++few;
      } else if (ctx.photo_views[l] < kappa) {
        if (!kept_views.empty() && kept_views[l] < kappa) ++dropped; else ++missed;
      }
    }
    const double md = std::max<size_t>(1, m);
    std::string text = "<b>" + Percent(enough / md) + "</b> of the sampled surface (" +
                       Thousands(m) + " samples) is seen by at least κ = " + std::to_string(kappa) +
                       " photos.";
    const std::vector<size_t> by_reason = UnobservableByReason(ctx);
    if (none + few > 0 && !by_reason.empty()) {
      text += " Not observable: " + Percent((none + few) / md) + " (" + Thousands(none) +
              " samples no candidate pose sees at all, " + Thousands(few) + " seen from fewer than κ "
              "candidate poses), left out of the multi-view requirement. Why, by the viewpoints stage: " +
              UnobservableWhy(ctx, by_reason, m) + ".";
    } else if (none + few > 0) {
      text += " Not observable: " + Percent((none + few) / md) + " — " + Thousands(none) +
              " samples no candidate camera position can see at all (hidden: narrow gaps between "
              "buildings, under overhangs, surfaces facing down or blocked by other parts of the "
              "mesh), " + Thousands(few) + " seen from fewer than κ candidate poses (too hidden or "
              "too oblique for " + std::to_string(kappa) + " photos); they are left out of the "
              "multi-view requirement.";
    }
    if (dropped > 0) {
      text += " " + Thousands(dropped) + " more fall below κ candidate poses because the graph "
              "dropped viewpoints (unreachable), so the plan leaves them out too.";
    }
    if (missed > 0) {
      text += " " + Thousands(missed) + " observable samples get fewer than κ photos.";
      warnings->push_back(Thousands(missed) + " samples that could be observed get fewer than κ = " +
                          std::to_string(kappa) + " photos (the plan does not meet the coverage requirement).");
    }
    if (!s.face_ground.empty()) {
      size_t ground = 0;
      for (uint8_t g : s.face_ground) ground += g != 0;
      if (ground > 0) {
        text += " Ground triangles (" + Thousands(ground) + ") are " +
                (std::any_of(s.sample_face.begin(), s.sample_face.end(),
                             [&](uint32_t f) { return f < s.face_ground.size() && s.face_ground[f]; })
                     ? std::string("sampled like the rest.")
                     : std::string("not a target (not sampled)."));
      }
    }
    if (s.stats.count("faces_downward_unsampled") && s.stats.at("faces_downward_unsampled") > 0) {
      text += " " + Thousands(static_cast<long long>(s.stats.at("faces_downward_unsampled"))) +
              " triangles facing down (undersides no drone camera sees) are not sampled.";
    }
    facts.push_back({"Coverage", text});
    if (none + few > 0 && (none + few) / md > 0.05) {
      warnings->push_back(Percent((none + few) / md) + " of the surface cannot be observed by κ = " +
                          std::to_string(kappa) + " photos from the candidate viewpoints.");
    }
  } else {
    facts.push_back({"Coverage", "unknown: no visibility.h5 was given (--visibility), so the photos "
                                 "seeing each sample were not counted."});
  }
  // Takeoff points.
  std::string takeoff;
  std::map<uint32_t, std::vector<size_t>> by_home;
  for (size_t k = 0; k < sorties; ++k) by_home[plan.sorties[k].home].push_back(k);
  for (const auto& [home, ks] : by_home) {
    const auto& so = plan.sorties[ks.front()];
    std::string which;
    if (sorties > 1) {
      which = ks.size() == 1 ? " (sortie " + std::to_string(ks[0] + 1) + ")" : " (sorties ";
      if (ks.size() > 1) {
        for (size_t i = 0; i < ks.size(); ++i) which += (i ? ", " : "") + std::to_string(ks[i] + 1);
        which += ")";
      }
    }
    takeoff += std::string(takeoff.empty() ? "" : "; ") +
               (so.has_latlon ? "<b>" + LatLon(so.lat, so.lon) + "</b>" : "viewpoint " + std::to_string(home) +
                                    " (local frame, no geographic position)") + which;
  }
  facts.push_back({by_home.size() > 1 ? "Takeoff points" : "Takeoff point", takeoff + "."});

  // Warnings.
  if (!sol.feasible) warnings->push_back("The solver reports the plan as infeasible (" + Esc(sol.status) + ").");
  if (!sol.status.empty() && sol.status != "feasible" && sol.status != "optimal" && sol.feasible &&
      sol.status.find("time") != std::string::npos) {
    const double limit = Pick(hdr.solution_params, {"time_limit"}, 0);
    warnings->push_back("The solver stopped at its time limit" +
                        (limit > 0 ? " of " + Num(limit) + " s" : std::string()) +
                        ": a longer run may find a cheaper plan.");
  }
  for (size_t k = 0; k < sorties && plan.planned; ++k) {
    if (plan.budget_j > 0 && plan.sorties[k].energy_j > plan.budget_j * (1 + 1e-9)) {
      warnings->push_back("Sortie " + std::to_string(k + 1) + " needs " + Num(plan.sorties[k].energy_j / 3600) +
                          " Wh, more than the battery budget of " + Num(plan.budget_j / 3600) + " Wh.");
    }
  }
  if (!plan.planned && sorties == 1 && batteries_needed > 1) {
    warnings->push_back("The plan is one flight but needs " + std::to_string(batteries_needed) +
                        " batteries: plan sorties (optimize battery_wh) to land and swap batteries.");
  }
  const double max_h = ctx.summary.value("flight", nlohmann::json::object()).value("max_height_above_takeoff_m", 0.0);
  if (max_h > 120) {
    warnings->push_back("Waypoints up to " + Fixed(max_h, 0) + " m above takeoff: above the 120 m "
                        "limit of the EU open category.");
  }
  if (ctx.graph) {
    size_t dropped = 0;
    for (uint8_t k : ctx.graph->kept) dropped += k == 0;
    if (dropped > 0) {
      warnings->push_back(Thousands(dropped) + " candidate viewpoints were dropped by the graph "
                          "stage (unreachable from the start).");
    }
  }
  std::string left_out;
  for (const auto& [key, value] : s.stats) {
    if (key.find("samples") != std::string::npos &&
        (key.find("buried") != std::string::npos || key.find("removed") != std::string::npos ||
         key.find("dropped") != std::string::npos) && value > 0) {
      std::string what = key == "enclosed_samples_dropped" ? "enclosed by other parts of the mesh"
                         : key == "buried_samples_dropped" ? "buried under other geometry"
                                                           : Esc(key);
      left_out += (left_out.empty() ? "" : ", ") + Thousands(std::llround(value)) + " " + what;
    }
  }
  if (!left_out.empty()) {
    warnings->push_back("Samples left out by the surface stage (no camera could see them): " +
                        left_out + ".");
  }
  if (!ctx.georeferenced) {
    warnings->push_back("The mesh is local and no geo_origin was given: no geographic coordinates.");
  }

  std::ostringstream out;
  out << "<dl class=\"facts\">\n";
  for (const auto& f : facts) out << "<dt>" << f.label << "</dt><dd>" << f.text << "</dd>\n";
  out << "</dl>\n";
  return out.str();
}

std::string SortiesTable(const SortiePlan& plan) {
  std::ostringstream out;
  out << "<table class=\"sorties\">\n<tr><th>sortie</th><th>home</th><th>takeoff</th><th>stops</th>"
      << "<th>photos</th><th>length</th><th>flight time</th><th>energy</th><th>of budget B</th></tr>\n";
  for (size_t k = 0; k < plan.sorties.size(); ++k) {
    const auto& s = plan.sorties[k];
    out << "<tr><td><span class=\"swatch\" style=\"background:" << SortieColour(static_cast<int>(k))
        << "\"></span>" << k + 1 << "</td><td>viewpoint " << s.home << "</td><td>"
        << (s.has_latlon ? LatLon(s.lat, s.lon) : std::string("–")) << "</td><td>" << s.stops
        << "</td><td>" << s.photos << "</td><td>" << Distance(s.length_m) << "</td><td>"
        << Duration(s.time_s) << "</td><td>" << Num(s.energy_j / 3600.0) << " Wh</td><td>"
        << (plan.budget_j > 0 ? Percent(s.energy_j / plan.budget_j) : std::string("–")) << "</td></tr>\n";
  }
  out << "</table>\n";
  return out.str();
}

// JSON for a <script> element: "</" would end it.
std::string ScriptSafe(const std::string& text) {
  std::string r;
  r.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] == '<' && i + 1 < text.size() && text[i + 1] == '/') r += "<\\";
    else r += text[i];
  }
  return r;
}

}  // namespace

std::vector<size_t> UnobservableByReason(const ExportContext& ctx) {
  if (!ctx.visibility || !ctx.viewpoints) return {};
  const auto& vis = *ctx.visibility;
  const auto& reason = ctx.viewpoints->unseen_reason;
  const size_t m = vis.constrained.size();
  if (m == 0 || reason.size() != m) return {};
  std::vector<size_t> by(kUnseenReasons, 0);
  for (size_t l = 0; l < m; ++l)
    if (!vis.constrained[l]) by[std::min<int>(reason[l], static_cast<int>(UnseenReason::kOther))]++;
  return by;
}

void WriteReportHtml(const ExportContext& ctx, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw Error(path + ": cannot create the file");
  const Headers hdr = ReadHeaders(ctx);
  const double d_view = ctx.viewpoints->stats.count("d_view_m") ? ctx.viewpoints->stats.at("d_view_m") : 0.0;
  const SortiePlan plan = BuildSorties(ctx);
  const DisplayMesh mesh = BuildDisplayMesh(ctx);
  std::vector<std::string> warnings;
  const std::string summary = PlainSummary(ctx, plan, hdr, d_view, &warnings);

  out << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      << "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
      << "<title>viewtour flight report</title>\n<style>\n" << report_assets::kReportCss
      << "</style>\n</head>\n<body>\n<h1>viewtour flight report</h1>\n";
  if (!ctx.visibility) {
    out << "<p class=\"note\">No visibility.h5 was given (--visibility): the per-sample view "
           "counts, their histogram and the coverage colours are not available.</p>\n";
  }
  out << "<section id=\"summary\">\n<h2>The plan in brief</h2>\n" << summary;
  out << "<div id=\"warnings\" class=\"" << (warnings.empty() ? "ok" : "warn") << "\">\n<h3>"
      << (warnings.empty() ? "No warnings" : "Warnings") << "</h3>\n";
  if (!warnings.empty()) {
    out << "<ul>\n";
    for (const auto& w : warnings) out << "<li>" << w << "</li>\n";
    out << "</ul>\n";
  }
  out << "</div>\n</section>\n";

  out << "<section id=\"view3d\">\n<h2>The plan in 3D</h2>\n"
      << "<p class=\"hint\">Drag to orbit, right-drag or shift-drag to pan, wheel to zoom; click a "
         "waypoint for its photos. Mesh: " << Thousands(mesh.faces.size() / 3) << " of "
      << Thousands(mesh.original_faces) << " triangles"
      << (mesh.cell_m > 0 ? std::string(mesh.ground_only ? " (the ground" : " (the mesh") +
                                " simplified on a " + Fixed(mesh.cell_m, 1) + " m grid for display)"
                          : std::string())
      << (ctx.visibility ? ", coloured by photos per sample (red 0, yellow κ, green ≥ 2κ, grey: no samples).</p>\n"
                         : ", grey (no visibility.h5: photos per sample unknown).</p>\n")
      << "<div class=\"viewer\"><div id=\"viewer-canvas\"></div>\n<div class=\"viewer-side\">\n"
      << "<fieldset id=\"layers\"><legend>Layers</legend>\n";
  // Frusta of every photo clutter a city-scale view: off by default above kFrustaShown photos
  // (a selected waypoint's frusta are always drawn).
  const bool frusta = ctx.flight.num_photos <= kFrustaShown;
  for (const char* layer : {"mesh", "path", "waypoints", "frusta", "homes"}) {
    const bool on = std::string(layer) != "frusta" || frusta;
    out << "<label><input type=\"checkbox\" data-layer=\"" << layer << "\"" << (on ? " checked" : "")
        << "> " << layer << (on ? "" : " (" + Thousands(ctx.flight.num_photos) + " photos)")
        << "</label>\n";
  }
  out << "</fieldset>\n<div id=\"waypoint-info\"><p class=\"hint\">No waypoint selected.</p></div>\n"
      << "</div></div>\n<noscript><p class=\"note\">The 3D view needs JavaScript.</p></noscript>\n"
      << "</section>\n";

  out << "<section id=\"sorties\">\n<h2>Sorties</h2>\n";
  if (!plan.planned) {
    out << "<p class=\"hint\">The solution was planned without a battery budget (optimize "
           "battery_wh 0): the tour is one sortie; the chart compares it with one battery's budget.</p>\n";
  }
  out << SortiesTable(plan) << SortiesChart(plan) << "</section>\n";

  out << "<section id=\"plots\">\n<h2>Coverage map</h2>\n" << CoverageMap(ctx, plan.wp_sortie)
      << "<h2>Views per sample</h2>\n" << HistogramPlot(ctx)
      << "<h2>Convergence</h2>\n" << ConvergencePlot(ctx)
      << "<h2>Energy per leg</h2>\n" << EnergyPlot(ctx) << "</section>\n";

  out << "<details id=\"details\">\n<summary>All figures (as in summary.json)</summary>\n<table>\n";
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
  out << "</table>\n</details>\n";

  out << "<script type=\"application/json\" id=\"viewtour-data\">"
      << ScriptSafe(SceneData(ctx, plan, mesh, d_view).dump()) << "</script>\n"
      << "<script>\n" << report_assets::kThreeJs << "\n</script>\n"
      << "<script>\n" << report_assets::kViewerJs << "\n</script>\n</body>\n</html>\n";
  out.flush();
  if (!out) throw Error(path + ": write failed");
}

}  // namespace viewtour
