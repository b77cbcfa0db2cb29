#include "stages/surface/reconstruct_like.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <unordered_map>
#include <vector>

#include "common/error.h"
#include "common/log.h"
#include "stages/surface/mesh_readers.h"

namespace viewtour {
namespace {

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}
// Uniform (0, 1) from a hash, and a standard normal by Box-Muller (no library distribution,
// so the file is the same with any standard library).
double Uniform(uint64_t h) { return ((h >> 11) + 0.5) * 0x1.0p-53; }
double Gaussian(uint64_t seed, uint64_t i) {
  double u1 = Uniform(SplitMix64(seed ^ (2 * i + 1) * 0x9e3779b97f4a7c15ULL));
  double u2 = Uniform(SplitMix64(seed ^ (2 * i + 2) * 0xc2b2ae3d27d4eb4fULL));
  return std::sqrt(-2 * std::log(u1)) * std::cos(2 * 3.14159265358979323846 * u2);
}

}  // namespace

ReconstructLikeStats MakeReconstructionLike(const std::string& input, const std::string& output,
                                            const ReconstructLikeOptions& opt) {
  if (opt.levels < 0 || opt.levels > 6) throw UsageError("--levels: expected 0..6");
  if (!(opt.jitter_m >= 0)) throw UsageError("--jitter_m: expected >= 0");
  if (!(opt.missing >= 0 && opt.missing < 1)) throw UsageError("--missing: expected [0, 1)");
  if (!(opt.unit_scale > 0)) throw UsageError("--unit_scale: expected > 0");
  MeshSoup mesh = ReadMesh(input, "highest");
  UpAxis up = mesh.declared_up;
  if (up == UpAxis::kUnknown) {
    UpAxisGuess g = GuessUpAxis(mesh);
    up = g.axis == UpAxis::kUnknown ? UpAxis::kZ : g.axis;
    if (g.axis == UpAxis::kUnknown) {
      spdlog::warn("{}: the geometry does not tell the up axis ({}); taking z", input, g.evidence);
    }
  }
  for (size_t i = 0; i + 2 < mesh.vertices.size(); i += 3) {
    double x = mesh.vertices[i], y = mesh.vertices[i + 1], z = mesh.vertices[i + 2];
    if (up == UpAxis::kY) mesh.vertices[i + 1] = -z, mesh.vertices[i + 2] = y;
    if (up == UpAxis::kX) mesh.vertices[i] = y, mesh.vertices[i + 1] = z, mesh.vertices[i + 2] = x;
  }
  ReconstructLikeStats st;
  st.faces_in = mesh.num_faces();

  // Weld exact duplicates so that splitting and jitter keep the surface connected.
  std::vector<double> v;
  std::vector<uint32_t> f;
  {
    std::map<std::array<double, 3>, uint32_t> index;
    std::vector<uint32_t> remap(mesh.num_vertices());
    for (size_t i = 0; i < mesh.num_vertices(); ++i) {
      std::array<double, 3> p{mesh.vertices[3 * i], mesh.vertices[3 * i + 1], mesh.vertices[3 * i + 2]};
      auto [it, fresh] = index.emplace(p, static_cast<uint32_t>(v.size() / 3));
      if (fresh) v.insert(v.end(), p.begin(), p.end());
      remap[i] = it->second;
    }
    for (uint32_t idx : mesh.faces) f.push_back(remap[idx]);
  }
  // Midpoint subdivision; midpoints are shared along edges.
  for (int level = 0; level < opt.levels; ++level) {
    std::unordered_map<uint64_t, uint32_t> mid;
    mid.reserve(f.size() * 2);
    auto midpoint = [&](uint32_t a, uint32_t b) {
      uint64_t key = a < b ? (uint64_t(a) << 32 | b) : (uint64_t(b) << 32 | a);
      auto [it, fresh] = mid.emplace(key, static_cast<uint32_t>(v.size() / 3));
      if (fresh) {
        double m[3];
        for (int k = 0; k < 3; ++k) m[k] = 0.5 * (v[3 * a + k] + v[3 * b + k]);
        v.insert(v.end(), m, m + 3);
      }
      return it->second;
    };
    std::vector<uint32_t> next;
    next.reserve(f.size() * 4);
    for (size_t t = 0; t < f.size(); t += 3) {
      uint32_t a = f[t], b = f[t + 1], c = f[t + 2];
      uint32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      next.insert(next.end(), {a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca});
    }
    f.swap(next);
  }
  // Jitter along the area-weighted vertex normal.
  const size_t nv = v.size() / 3;
  std::vector<double> vn(3 * nv, 0);
  for (size_t t = 0; t < f.size(); t += 3) {
    const double *a = &v[3 * f[t]], *b = &v[3 * f[t + 1]], *c = &v[3 * f[t + 2]];
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    for (int k = 0; k < 3; ++k)
      for (int q = 0; q < 3; ++q) vn[3 * f[t + k] + q] += n[q];
  }
  std::vector<double> out_v(v);
  for (size_t i = 0; i < nv; ++i) {
    double len = std::sqrt(vn[3 * i] * vn[3 * i] + vn[3 * i + 1] * vn[3 * i + 1] + vn[3 * i + 2] * vn[3 * i + 2]);
    if (len <= 0) continue;
    double d = opt.jitter_m * Gaussian(opt.seed, i);
    for (int k = 0; k < 3; ++k) out_v[3 * i + k] += d * vn[3 * i + k] / len;
  }
  // Holes, then the file.
  namespace fs = std::filesystem;
  const std::string tmp = output + ".tmp";
  FILE* file = std::fopen(tmp.c_str(), "w");
  if (!file) throw InputError(output + ": cannot write the output file");
  std::fprintf(file, "# reconstruction-like copy of %s: levels %d, jitter %g m, missing %g, seed %llu\n",
               fs::path(input).filename().c_str(), opt.levels, opt.jitter_m, opt.missing,
               static_cast<unsigned long long>(opt.seed));
  std::fprintf(file, "o mesh\n");
  for (size_t i = 0; i < nv; ++i) {
    double x = out_v[3 * i] * opt.unit_scale, y = out_v[3 * i + 1] * opt.unit_scale,
           z = out_v[3 * i + 2] * opt.unit_scale;
    if (opt.y_up) std::fprintf(file, "v %.4f %.4f %.4f\n", x, z, -y);
    else std::fprintf(file, "v %.4f %.4f %.4f\n", x, y, z);
  }
  for (size_t t = 0; t < f.size(); t += 3) {
    if (Uniform(SplitMix64(opt.seed * 0x100000001b3ULL ^ (t / 3 + 0x51ed27))) < opt.missing) {
      ++st.faces_removed;
      continue;
    }
    std::fprintf(file, "f %u %u %u\n", f[t] + 1, f[t + 1] + 1, f[t + 2] + 1);
    ++st.faces_out;
  }
  st.vertices_out = nv;
  bool ok = std::fflush(file) == 0;
  ok = std::fclose(file) == 0 && ok;
  std::error_code ec;
  if (!ok) {
    fs::remove(tmp, ec);
    throw Error(output + ": writing failed (disk full?)");
  }
  fs::rename(tmp, output, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(output + ": cannot rename the temporary file into place");
  }
  return st;
}

}  // namespace viewtour
