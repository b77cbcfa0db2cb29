#include "stages/surface/poisson_sampling.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/point_generators_3.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include "common/error.h"
#include "common/log.h"

namespace viewtour {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// One candidate: its cell key, its global index (its order inside a cell is a hash of it),
// and its offset from the cell's corner (float is plenty: offsets are below one cell).
struct Candidate {
  uint64_t key;
  uint32_t index;
  float off[3];
};
static_assert(sizeof(Candidate) == 24, "Candidate should stay compact");

struct Cell {
  uint64_t key;
  uint32_t begin, end;  // range in the sorted candidates; kept ones are moved to the front
  uint32_t kept;
};

// Cells of size r; blocks of 8×8×8 cells; 8 block colours by coordinate parity.
class Grid {
 public:
  Grid(const std::array<double, 3>& lo, const std::array<double, 3>& hi, double r) : r_(r) {
    double cells_total = 1;
    for (int a = 0; a < 3; ++a) {
      origin_[a] = lo[a] - r;
      double n = std::floor((hi[a] - origin_[a]) / r) + 2;
      cells_total *= n;
      n_[a] = static_cast<int64_t>(n);
      nb_[a] = (n_[a] + 7) / 8;
    }
    if (cells_total > 1e17) {
      throw UsageError("--sample_spacing: " + std::to_string(r) +
                       " m is too small for a scene this large");
    }
    num_blocks_ = static_cast<uint64_t>(nb_[0]) * nb_[1] * nb_[2];
  }
  std::array<int64_t, 3> CellOf(const double* p) const {
    std::array<int64_t, 3> c;
    for (int a = 0; a < 3; ++a) {
      c[a] = static_cast<int64_t>(std::floor((p[a] - origin_[a]) / r_));
      c[a] = std::clamp<int64_t>(c[a], 0, n_[a] - 1);
    }
    return c;
  }
  bool Inside(const std::array<int64_t, 3>& c) const {
    for (int a = 0; a < 3; ++a)
      if (c[a] < 0 || c[a] >= n_[a]) return false;
    return true;
  }
  // colour * blocks + block index, or -1 outside the grid.
  int64_t BlockKey(int64_t bx, int64_t by, int64_t bz) const {
    if (bx < 0 || by < 0 || bz < 0 || bx >= nb_[0] || by >= nb_[1] || bz >= nb_[2]) return -1;
    uint64_t colour = (bx & 1) + 2 * (by & 1) + 4 * (bz & 1);
    uint64_t block = static_cast<uint64_t>(bx + nb_[0] * (by + nb_[1] * bz));
    return static_cast<int64_t>(colour * num_blocks_ + block);
  }
  static uint64_t Inner(const std::array<int64_t, 3>& c) {
    return (c[0] & 7) + 8 * ((c[1] & 7) + 8 * (c[2] & 7));
  }
  uint64_t Key(const std::array<int64_t, 3>& c) const {
    return (static_cast<uint64_t>(BlockKey(c[0] >> 3, c[1] >> 3, c[2] >> 3)) << 9) | Inner(c);
  }
  std::array<int64_t, 3> Decode(uint64_t key) const {
    uint64_t inner = key & 511, rest = key >> 9;
    uint64_t block = rest % num_blocks_;
    int64_t bx = block % nb_[0], by = (block / nb_[0]) % nb_[1], bz = block / (nb_[0] * nb_[1]);
    return {bx * 8 + static_cast<int64_t>(inner & 7),
            by * 8 + static_cast<int64_t>((inner >> 3) & 7),
            bz * 8 + static_cast<int64_t>(inner >> 6)};
  }
  uint64_t Colour(uint64_t key) const { return (key >> 9) / num_blocks_; }
  double Corner(int a, int64_t c) const { return origin_[a] + c * r_; }

 private:
  double r_;
  std::array<double, 3> origin_;
  std::array<int64_t, 3> n_, nb_;
  uint64_t num_blocks_;
};

// Open-addressing hash map block key -> block index (load <= 1/4, so probes stay short).
class BlockIndex {
 public:
  explicit BlockIndex(const std::vector<uint64_t>& keys) {
    size_t cap = 16;
    while (cap < keys.size() * 4) cap <<= 1;
    mask_ = cap - 1;
    keys_.assign(cap, kEmpty);
    values_.resize(cap);
    for (uint32_t i = 0; i < keys.size(); ++i) {
      size_t h = SplitMix64(keys[i]) & mask_;
      while (keys_[h] != kEmpty) h = (h + 1) & mask_;
      keys_[h] = keys[i];
      values_[h] = i;
    }
  }
  int64_t Find(uint64_t key) const {
    size_t h = SplitMix64(key) & mask_;
    while (keys_[h] != kEmpty) {
      if (keys_[h] == key) return values_[h];
      h = (h + 1) & mask_;
    }
    return -1;
  }

 private:
  static constexpr uint64_t kEmpty = std::numeric_limits<uint64_t>::max();
  size_t mask_;
  std::vector<uint64_t> keys_;
  std::vector<uint32_t> values_;
};

double TriangleArea(const double* a, const double* b, const double* c) {
  double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  double x = u[1] * v[2] - u[2] * v[1], y = u[2] * v[0] - u[0] * v[2],
         z = u[0] * v[1] - u[1] * v[0];
  return 0.5 * std::sqrt(x * x + y * y + z * z);
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

double Distance(const double* a, const double* b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

}  // namespace

PoissonResult PoissonDiskSample(const std::vector<double>& vertices,
                                const std::vector<uint32_t>& faces,
                                const std::vector<uint8_t>& eligible,
                                const PoissonOptions& options) {
  PoissonResult result;
  const auto start = std::chrono::steady_clock::now();
  const double r = options.spacing_m;
  if (!(r > 0)) throw UsageError("--sample_spacing must be positive");
  const size_t num_faces = faces.size() / 3;
  auto vertex = [&](size_t f, int k) { return &vertices[3 * faces[3 * f + k]]; };
  auto is_eligible = [&](size_t f) { return eligible.empty() || eligible[f] != 0; };

  // Bounding box of the eligible faces.
  std::array<double, 3> lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  bool any = false;
  for (size_t f = 0; f < num_faces; ++f) {
    if (!is_eligible(f)) continue;
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], vertex(f, k)[a]);
        hi[a] = std::max(hi[a], vertex(f, k)[a]);
      }
    any = true;
  }
  if (!any) return result;
  Grid grid(lo, hi, r);

  // Candidate counts per face: random ones (area-weighted, randomised rounding) and fill ones.
  std::vector<uint64_t> random_begin(num_faces + 1, 0), fill_begin(num_faces + 1, 0);
  const double half = r / 2;
  for (size_t f = 0; f < num_faces; ++f) {
    uint64_t n_random = 0, n_fill = 0;
    if (is_eligible(f)) {
      double area = TriangleArea(vertex(f, 0), vertex(f, 1), vertex(f, 2));
      result.area_m2 += area;
      double expected = area * options.candidates_per_r2 / (r * r);
      double u = (SplitMix64(options.seed * 0x100000001b3ULL ^ (2 * f + 1)) >> 11) * 0x1.0p-53;
      n_random = static_cast<uint64_t>(expected);
      if (u < expected - std::floor(expected)) ++n_random;
      if (options.fill) {
        n_fill = 1;  // centroid
        for (int k = 0; k < 3; ++k) {
          double len = Distance(vertex(f, k), vertex(f, (k + 1) % 3));
          n_fill += std::max<uint64_t>(1, static_cast<uint64_t>(std::ceil(len / half)));
        }
      }
    }
    random_begin[f + 1] = random_begin[f] + n_random;
    fill_begin[f + 1] = fill_begin[f] + n_fill;
  }
  const uint64_t n_random_total = random_begin[num_faces];
  const uint64_t n_total = n_random_total + fill_begin[num_faces];
  // 24 bytes per candidate: refuse what would need more than ~12 GB rather than die.
  if (n_total >= std::numeric_limits<uint32_t>::max() || n_total > 500000000ULL) {
    throw UsageError("--sample_spacing: " + std::to_string(r) + " m needs " +
                     std::to_string(n_total) + " candidates, more than 5e8; use a larger spacing");
  }
  result.candidates = n_random_total;
  result.fill_candidates = n_total - n_random_total;

  std::vector<Candidate> candidates(n_total);
  auto store = [&](uint64_t index, const double* p) {
    auto cell = grid.CellOf(p);
    Candidate& c = candidates[index];
    c.key = grid.Key(cell);
    c.index = static_cast<uint32_t>(index);
    for (int a = 0; a < 3; ++a) c.off[a] = static_cast<float>(p[a] - grid.Corner(a, cell[a]));
  };
  tbb::parallel_for(tbb::blocked_range<size_t>(0, num_faces, 256),
                    [&](const tbb::blocked_range<size_t>& range) {
    for (size_t f = range.begin(); f != range.end(); ++f) {
      const double *a = vertex(f, 0), *b = vertex(f, 1), *c = vertex(f, 2);
      uint64_t n = random_begin[f + 1] - random_begin[f];
      if (n > 0) {
        CGAL::Random rng(static_cast<unsigned>(SplitMix64(options.seed ^ (2 * f + 2)) >> 33));
        Kernel::Triangle_3 tri(Kernel::Point_3(a[0], a[1], a[2]),
                               Kernel::Point_3(b[0], b[1], b[2]),
                               Kernel::Point_3(c[0], c[1], c[2]));
        CGAL::Random_points_in_triangle_3<Kernel::Point_3> gen(tri, rng);
        for (uint64_t i = 0; i < n; ++i, ++gen) {
          double p[3] = {gen->x(), gen->y(), gen->z()};
          store(random_begin[f] + i, p);
        }
      }
      uint64_t idx = n_random_total + fill_begin[f];
      if (fill_begin[f + 1] == fill_begin[f]) continue;
      double centroid[3];
      for (int k = 0; k < 3; ++k) centroid[k] = (a[k] + b[k] + c[k]) / 3;
      store(idx++, centroid);
      const double* corner[3] = {a, b, c};
      for (int k = 0; k < 3; ++k) {
        const double *p0 = corner[k], *p1 = corner[(k + 1) % 3];
        uint64_t steps = std::max<uint64_t>(
            1, static_cast<uint64_t>(std::ceil(Distance(p0, p1) / half)));
        for (uint64_t s = 0; s < steps; ++s) {
          double t = static_cast<double>(s) / steps, p[3];
          for (int q = 0; q < 3; ++q) p[q] = p0[q] + t * (p1[q] - p0[q]);
          store(idx++, p);
        }
      }
    }
  });

  // Sort by cell, then by index: inside a cell the random candidates come first (in the
  // order of their faces, and uniformly at random within a face), then the fill candidates.
  spdlog::debug("poisson: {} candidates generated, {:.2f} s", n_total, Seconds(start));
  tbb::parallel_sort(candidates.begin(), candidates.end(),
                     [](const Candidate& x, const Candidate& y) {
                       return x.key != y.key ? x.key < y.key : x.index < y.index;
                     });

  std::vector<Cell> cells;
  for (uint32_t i = 0; i < candidates.size();) {
    uint32_t j = i;
    while (j < candidates.size() && candidates[j].key == candidates[i].key) ++j;
    cells.push_back({candidates[i].key, i, j, 0});
    i = j;
  }
  spdlog::debug("poisson: sorted, {} cells, {:.2f} s", cells.size(), Seconds(start));
  // Blocks (runs of cells sharing key >> 9), grouped by colour.
  std::vector<uint32_t> block_begin;
  for (uint32_t i = 0; i < cells.size(); ++i) {
    if (i == 0 || (cells[i].key >> 9) != (cells[i - 1].key >> 9)) block_begin.push_back(i);
  }
  block_begin.push_back(static_cast<uint32_t>(cells.size()));
  // Per block: its key and a 512-bit mask of the cells present; a cell's index is the block's
  // first cell plus the number of present cells before it.
  const size_t num_blocks = block_begin.size() - 1;
  std::vector<uint64_t> block_key(num_blocks);
  std::vector<std::array<uint64_t, 8>> block_mask(num_blocks);
  for (size_t b = 0; b < num_blocks; ++b) {
    block_key[b] = cells[block_begin[b]].key >> 9;
    block_mask[b].fill(0);
    for (uint32_t ci = block_begin[b]; ci < block_begin[b + 1]; ++ci) {
      uint64_t inner = cells[ci].key & 511;
      block_mask[b][inner >> 6] |= uint64_t{1} << (inner & 63);
    }
  }
  BlockIndex block_index(block_key);
  auto cell_in_block = [&](int64_t b, uint64_t inner) -> int64_t {
    const auto& m = block_mask[b];
    uint64_t word = inner >> 6, bit = inner & 63;
    if (!((m[word] >> bit) & 1)) return -1;
    int64_t before = __builtin_popcountll(m[word] & ((uint64_t{1} << bit) - 1));
    for (uint64_t w = 0; w < word; ++w) before += __builtin_popcountll(m[w]);
    return block_begin[b] + before;
  };
  std::array<size_t, 9> colour_begin{};
  {
    size_t b = 0;
    for (uint64_t colour = 0; colour < 8; ++colour) {
      colour_begin[colour] = b;
      while (b + 1 < block_begin.size() && grid.Colour(cells[block_begin[b]].key) == colour) ++b;
    }
    colour_begin[8] = block_begin.size() - 1;
  }

  // A small margin so that the float test still guarantees >= r in double.
  const float r2 = static_cast<float>(r * r * (1 + 4e-6));
  const float rf = static_cast<float>(r);
  // nb[27]: the block indices around this cell's block ((dz+1)*9 + (dy+1)*3 + dx+1), -1 = none.
  auto process_cell = [&](uint32_t ci, const int64_t* nb, const std::array<int64_t, 3>& bc) {
    Cell& cell = cells[ci];
    auto c = grid.Decode(cell.key);
    // Neighbouring cells holding kept samples, with their corner offsets relative to this one.
    int64_t neighbours[27];
    float shift[27][3];
    // The cell itself first: most candidates are rejected by a sample of their own cell.
    neighbours[0] = ci;
    shift[0][0] = shift[0][1] = shift[0][2] = 0;
    int count = 1;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          std::array<int64_t, 3> n{c[0] + dx, c[1] + dy, c[2] + dz};
          if (dx == 0 && dy == 0 && dz == 0) continue;
          int64_t b = nb[((n[2] >> 3) - bc[2] + 1) * 9 + ((n[1] >> 3) - bc[1] + 1) * 3 +
                         ((n[0] >> 3) - bc[0] + 1)];
          if (b < 0) continue;
          int64_t ni = cell_in_block(b, Grid::Inner(n));
          if (ni < 0) continue;
          neighbours[count] = ni;
          shift[count][0] = dx * rf, shift[count][1] = dy * rf, shift[count][2] = dz * rf;
          ++count;
        }
    for (uint32_t i = cell.begin; i < cell.end; ++i) {
      const Candidate& p = candidates[i];
      bool free = true;
      for (int k = 0; k < count && free; ++k) {
        const Cell& nc = cells[neighbours[k]];
        for (uint32_t j = nc.begin; j < nc.begin + nc.kept; ++j) {
          const Candidate& q = candidates[j];
          float x = shift[k][0] + q.off[0] - p.off[0];
          float y = shift[k][1] + q.off[1] - p.off[1];
          float z = shift[k][2] + q.off[2] - p.off[2];
          if (x * x + y * y + z * z < r2) {
            free = false;
            break;
          }
        }
      }
      if (free) {
        std::swap(candidates[cell.begin + cell.kept], candidates[i]);
        ++cell.kept;
      }
    }
  };
  for (int colour = 0; colour < 8; ++colour) {
    tbb::parallel_for(tbb::blocked_range<size_t>(colour_begin[colour], colour_begin[colour + 1]),
                      [&](const tbb::blocked_range<size_t>& range) {
      for (size_t b = range.begin(); b != range.end(); ++b) {
        auto c0 = grid.Decode(block_key[b] << 9);
        std::array<int64_t, 3> bc{c0[0] >> 3, c0[1] >> 3, c0[2] >> 3};
        int64_t nb[27];
        for (int dz = -1; dz <= 1; ++dz)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              int64_t key = grid.BlockKey(bc[0] + dx, bc[1] + dy, bc[2] + dz);
              nb[(dz + 1) * 9 + (dy + 1) * 3 + dx + 1] = key < 0 ? -1 : block_index.Find(key);
            }
        for (uint32_t ci = block_begin[b]; ci < block_begin[b + 1]; ++ci) process_cell(ci, nb, bc);
      }
    });
  }

  spdlog::debug("poisson: elimination done, {:.2f} s", Seconds(start));
  // Gather the kept candidates, ordered by face and index.
  std::vector<std::pair<uint32_t, uint32_t>> kept;  // (face, sorted-candidate position)
  for (const Cell& cell : cells)
    for (uint32_t i = cell.begin; i < cell.begin + cell.kept; ++i) {
      uint64_t idx = candidates[i].index;
      const std::vector<uint64_t>& begin = idx < n_random_total ? random_begin : fill_begin;
      uint64_t local = idx < n_random_total ? idx : idx - n_random_total;
      uint32_t face = static_cast<uint32_t>(
          std::upper_bound(begin.begin(), begin.end(), local) - begin.begin() - 1);
      kept.emplace_back(face, i);
    }
  tbb::parallel_sort(kept.begin(), kept.end(), [&](const auto& x, const auto& y) {
    if (x.first != y.first) return x.first < y.first;
    return candidates[x.second].index < candidates[y.second].index;
  });
  result.points.resize(kept.size() * 3);
  result.face.resize(kept.size());
  for (size_t s = 0; s < kept.size(); ++s) {
    const Candidate& c = candidates[kept[s].second];
    auto cell = grid.Decode(c.key);
    for (int a = 0; a < 3; ++a)
      result.points[3 * s + a] = grid.Corner(a, cell[a]) + static_cast<double>(c.off[a]);
    result.face[s] = kept[s].first;
  }
  return result;
}

}  // namespace viewtour
