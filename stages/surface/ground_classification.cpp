#include "stages/surface/ground_classification.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace viewtour {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

// Calls f(p) for the lattice points of a triangle (barycentric steps of 1/n, n chosen so that
// neighbouring points are at most `step` apart in the xy projection): its corners, its edges
// and its interior. n = 1 gives the three corners and the centroid.
template <typename F>
void ForEachLatticePoint(const double* a, const double* b, const double* c, double step, F&& f) {
  auto len2 = [](const double* p, const double* q) {
    return std::hypot(p[0] - q[0], p[1] - q[1]);
  };
  double longest = std::max({len2(a, b), len2(b, c), len2(c, a)});
  int64_t n = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(longest / step)));
  n = std::min<int64_t>(n, 4096);
  double p[3];
  for (int64_t i = 0; i <= n; ++i)
    for (int64_t j = 0; i + j <= n; ++j) {
      double u = double(i) / n, v = double(j) / n, w = 1 - u - v;
      for (int k = 0; k < 3; ++k) p[k] = w * a[k] + u * b[k] + v * c[k];
      f(p);
    }
  if (n == 1) {
    for (int k = 0; k < 3; ++k) p[k] = (a[k] + b[k] + c[k]) / 3;
    f(p);
  }
}

// In-place running min (or max) over windows of 2h+1 along a strided line of n values
// (van Herk / Gil-Werman: three comparisons per value whatever h). Values outside the line
// are the identity (+inf for min, -inf for max).
template <bool kMin>
void SlidingExtreme(double* data, int64_t n, int64_t stride, int64_t h, std::vector<double>& g,
                    std::vector<double>& hbuf) {
  const int64_t w = 2 * h + 1;
  const double identity = kMin ? kInf : -kInf;
  auto op = [](double x, double y) { return kMin ? std::min(x, y) : std::max(x, y); };
  // Padded line: h identities, the values, then enough identities to fill the last block.
  int64_t padded = ((n + 2 * h + w - 1) / w) * w;
  g.assign(padded, identity);
  hbuf.assign(padded, identity);
  std::vector<double> line(padded, identity);
  for (int64_t i = 0; i < n; ++i) line[h + i] = data[i * stride];
  for (int64_t b = 0; b < padded; b += w) {
    g[b] = line[b];
    for (int64_t i = 1; i < w; ++i) g[b + i] = op(g[b + i - 1], line[b + i]);
    hbuf[b + w - 1] = line[b + w - 1];
    for (int64_t i = w - 2; i >= 0; --i) hbuf[b + i] = op(hbuf[b + i + 1], line[b + i]);
  }
  // Window of output i covers padded [i, i + w - 1].
  for (int64_t i = 0; i < n; ++i) data[i * stride] = op(hbuf[i], g[i + w - 1]);
}

class Raster {
 public:
  Raster(int64_t nx, int64_t ny) : nx_(nx), ny_(ny) {}
  // Square-window min (kMin) or max filter of half-width h, separable (rows then columns).
  template <bool kMin>
  void Filter(std::vector<double>* z, int64_t h) const {
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, ny_, 16), [&](const tbb::blocked_range<int64_t>& r) {
      std::vector<double> g, hb;
      for (int64_t y = r.begin(); y != r.end(); ++y)
        SlidingExtreme<kMin>(z->data() + y * nx_, nx_, 1, h, g, hb);
    });
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, nx_, 16), [&](const tbb::blocked_range<int64_t>& r) {
      std::vector<double> g, hb;
      for (int64_t x = r.begin(); x != r.end(); ++x)
        SlidingExtreme<kMin>(z->data() + x, ny_, nx_, h, g, hb);
    });
  }

 private:
  int64_t nx_, ny_;
};

}  // namespace

GroundClassResult ClassifyGround(const std::vector<double>& vertices,
                                 const std::vector<uint32_t>& faces,
                                 const GroundClassOptions& opt) {
  GroundClassResult res;
  const size_t nf = faces.size() / 3;
  res.ground.assign(nf, 0);
  if (nf == 0) return res;
  double lo[2] = {kInf, kInf}, hi[2] = {-kInf, -kInf};
  for (size_t i = 0; i + 2 < vertices.size(); i += 3)
    for (int a = 0; a < 2; ++a) {
      lo[a] = std::min(lo[a], vertices[i + a]);
      hi[a] = std::max(hi[a], vertices[i + a]);
    }
  double cell = opt.cell_m > 0 ? opt.cell_m
                               : std::max(1.0, std::sqrt((hi[0] - lo[0]) * (hi[1] - lo[1]) / 4e6));
  res.cell_m = cell;
  const int64_t nx = static_cast<int64_t>(std::floor((hi[0] - lo[0]) / cell)) + 1;
  const int64_t ny = static_cast<int64_t>(std::floor((hi[1] - lo[1]) / cell)) + 1;
  const size_t ncells = static_cast<size_t>(nx * ny);
  auto cell_of = [&](const double* p) -> size_t {
    int64_t cx = std::clamp<int64_t>(static_cast<int64_t>(std::floor((p[0] - lo[0]) / cell)), 0, nx - 1);
    int64_t cy = std::clamp<int64_t>(static_cast<int64_t>(std::floor((p[1] - lo[1]) / cell)), 0, ny - 1);
    return static_cast<size_t>(cy * nx + cx);
  };
  auto vertex = [&](size_t f, int k) { return &vertices[3 * faces[3 * f + k]]; };
  const double cos_up = std::cos(opt.max_face_slope_deg * kPi / 180);
  std::vector<uint8_t> upward(nf, 0);
  for (size_t f = 0; f < nf; ++f) {
    const double *a = vertex(f, 0), *b = vertex(f, 1), *c = vertex(f, 2);
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    upward[f] = len > 0 && n[2] / len >= cos_up;
  }

  // 1. Lowest surface per cell (of all faces: a building standing on nothing has its wall
  //    bottoms or its floor as the ground level, not its roof).
  std::vector<double> z(ncells, kInf);
  const double step = cell / 2;
  for (size_t f = 0; f < nf; ++f) {
    ForEachLatticePoint(vertex(f, 0), vertex(f, 1), vertex(f, 2), step, [&](const double* p) {
      size_t c = cell_of(p);
      z[c] = std::min(z[c], p[2]);
    });
  }
  for (size_t c = 0; c < ncells; ++c) res.cells += std::isfinite(z[c]);

  // 2. Progressive morphological filter: openings with windows 3, 5, 9, 17, ... cells; a cell
  //    more than dh_k above the opened surface is not terrain. Empty cells take no part.
  Raster raster(nx, ny);
  std::vector<uint8_t> off_ground(ncells, 0);
  std::vector<double> surface = z, work;
  int64_t prev_w = 1;
  // (Windows wider than twice the grid remove nothing more.)
  const int64_t max_h = std::clamp<int64_t>(static_cast<int64_t>(opt.max_window_m / cell / 2), 1,
                                            std::max(nx, ny));
  for (int64_t h = 1; h <= max_h; h *= 2) {
    const int64_t w = 2 * h + 1;
    double dh = std::min(opt.max_height_m,
                         opt.height_tol_m + (prev_w > 1 ? opt.slope * (w - prev_w) * cell : 0.0));
    prev_w = w;
    work = surface;                        // empty cells are +inf: ignored by the min
    raster.Filter<true>(&work, h);
    for (size_t c = 0; c < ncells; ++c)    // ... and -inf for the max
      if (!std::isfinite(surface[c])) work[c] = -kInf;
    raster.Filter<false>(&work, h);
    for (size_t c = 0; c < ncells; ++c) {
      if (!std::isfinite(surface[c])) continue;
      if (z[c] - work[c] > dh) off_ground[c] = 1;
      surface[c] = work[c];
    }
  }
  // Terrain height per cell: its own lowest surface where it is terrain, the opened surface
  // where something stands on it.
  std::vector<double>& dtm = surface;
  for (size_t c = 0; c < ncells; ++c) {
    if (!std::isfinite(z[c])) continue;
    if (!off_ground[c]) dtm[c] = z[c], ++res.ground_cells;
  }

  // 3. Faces: upward-facing, and at least half of their lattice points within height_tol_m of
  //    the highest terrain height of the 3 x 3 cells around them. (A wall base modelled below
  //    the terrain makes the cells on the wall line a one-cell pit; the terrain next to it is
  //    still level with the cells beyond.)
  std::vector<double> near_top(ncells, -kInf);
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, ny, 16), [&](const tbb::blocked_range<int64_t>& r) {
    for (int64_t y = r.begin(); y != r.end(); ++y)
      for (int64_t x = 0; x < nx; ++x) {
        double best = -kInf;
        for (int64_t dy = -1; dy <= 1; ++dy)
          for (int64_t dx = -1; dx <= 1; ++dx) {
            int64_t gx = x + dx, gy = y + dy;
            if (gx < 0 || gy < 0 || gx >= nx || gy >= ny) continue;
            double d = dtm[static_cast<size_t>(gy * nx + gx)];
            if (std::isfinite(d)) best = std::max(best, d);
          }
        near_top[static_cast<size_t>(y * nx + x)] = best;
      }
  });
  res.height.assign(nf, std::numeric_limits<float>::quiet_NaN());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nf, 1024), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t f = r.begin(); f != r.end(); ++f) {
      if (!upward[f]) continue;
      uint64_t total = 0, on = 0;
      double sum = 0;
      ForEachLatticePoint(vertex(f, 0), vertex(f, 1), vertex(f, 2), step, [&](const double* p) {
        ++total;
        double h = p[2] - near_top[cell_of(p)];
        sum += h;
        on += h <= opt.height_tol_m;
      });
      res.ground[f] = 2 * on >= total;
      res.height[f] = static_cast<float>(sum / total);
    }
  });
  // 4. Upward patches: faces that face up and share a vertex form patches (a TIN, a roof
  //    plane; walls separate them). A patch with at least half of its area tagged by step 3 is
  //    ground as a whole: terrain rising more than the filter's thresholds (dunes, a hill)
  //    stays ground as long as it is reached without crossing anything steep.
  {
    std::vector<uint32_t> parent(nf);
    for (size_t f = 0; f < nf; ++f) parent[f] = static_cast<uint32_t>(f);
    auto find = [&](uint32_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    std::vector<uint32_t> first_face(vertices.size() / 3, UINT32_MAX);
    for (size_t f = 0; f < nf; ++f) {
      if (!upward[f]) continue;
      for (int k = 0; k < 3; ++k) {
        uint32_t& ff = first_face[faces[3 * f + k]];
        if (ff == UINT32_MAX) {
          ff = static_cast<uint32_t>(f);
          continue;
        }
        uint32_t a = find(ff), b = find(static_cast<uint32_t>(f));
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
      }
    }
    std::vector<double> patch_area(nf, 0), patch_ground(nf, 0), face_area(nf, 0);
    for (size_t f = 0; f < nf; ++f) {
      if (!upward[f]) continue;
      const double *a = vertex(f, 0), *b = vertex(f, 1), *c = vertex(f, 2);
      double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
      double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      face_area[f] = 0.5 * std::sqrt(std::pow(u[1] * v[2] - u[2] * v[1], 2) +
                                     std::pow(u[2] * v[0] - u[0] * v[2], 2) +
                                     std::pow(u[0] * v[1] - u[1] * v[0], 2));
      uint32_t root = find(static_cast<uint32_t>(f));
      patch_area[root] += face_area[f];
      if (res.ground[f]) patch_ground[root] += face_area[f];
    }
    for (size_t f = 0; f < nf; ++f) {
      if (!upward[f] || res.ground[f]) continue;
      uint32_t root = find(static_cast<uint32_t>(f));
      if (patch_area[root] > 0 && 2 * patch_ground[root] >= patch_area[root]) {
        res.ground[f] = 1;
        ++res.grown;
      }
    }
  }
  // 5. No terrain: when the tagged faces cover less than min_cover of the area the mesh covers
  //    in plan, they are not a terrain but a few low upward faces of buildings standing on
  //    nothing (a floor wound up, a step, a jittered sliver): nothing is tagged.
  double tagged_plan = 0;
  for (size_t f = 0; f < nf; ++f) {
    if (!res.ground[f]) continue;
    const double *a = vertex(f, 0), *b = vertex(f, 1), *c = vertex(f, 2);
    tagged_plan += 0.5 * std::abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]));
  }
  res.plan_share = res.cells > 0 ? tagged_plan / (double(res.cells) * cell * cell) : 0;
  if (res.plan_share < opt.min_cover) {
    std::fill(res.ground.begin(), res.ground.end(), 0);
    res.grown = 0;
    res.rejected = true;
  }
  for (uint8_t g : res.ground) res.tagged += g;
  return res;
}

}  // namespace viewtour
