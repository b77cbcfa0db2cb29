#include "stages/surface/surface_stage.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include <spdlog/fmt/fmt.h>

#include "common/error.h"
#include "common/log.h"
#include "common/mesh_files.h"
#include "stages/surface/enclosed_samples.h"
#include "stages/surface/ground_classification.h"
#include "stages/surface/mesh_cleaning.h"
#include "stages/surface/mesh_readers.h"
#include "stages/surface/poisson_sampling.h"
#include "stages/surface/sample_normals.h"

namespace viewtour {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
// Re-centring: the origin is the bounding-box minimum floored to this many metres.
constexpr double kOriginStepM = 100.0;
// Buried-sample test (docs/surface.md): ray origin offset along the normal, and how far above
// a sample a downward-facing ground face (a building's base) still buries it.
constexpr double kBuriedOffsetM = 0.01;
constexpr double kBuriedBaseReachM = 1.0;
// Enclosed samples of a soup (docs/surface.md): the rising-ray vote runs when fewer than this
// share of the faces belong to closed components.
constexpr double kSoupClosedShare = 0.5;

const char* AxisName(UpAxis a) {
  switch (a) {
    case UpAxis::kX: return "x";
    case UpAxis::kY: return "y";
    case UpAxis::kZ: return "z";
    default: return "unknown";
  }
}

// Rotates a source frame with the given up axis to Z-up (right-handed, a proper rotation).
void ToZUp(UpAxis up, std::vector<double>* v) {
  for (size_t i = 0; i + 2 < v->size(); i += 3) {
    double x = (*v)[i], y = (*v)[i + 1], z = (*v)[i + 2];
    if (up == UpAxis::kY) {  // glTF / Blender convention: (x, y, z) -> (x, -z, y)
      (*v)[i + 1] = -z;
      (*v)[i + 2] = y;
    } else if (up == UpAxis::kX) {  // cyclic: (x, y, z) -> (y, z, x)
      (*v)[i] = y;
      (*v)[i + 1] = z;
      (*v)[i + 2] = x;
    }
  }
}

void CheckOutputWritable(const std::string& output) {
  fs::path dir = fs::path(output).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::exists(dir, ec)) {
    throw InputError(output + ": output folder " + dir.string() + " does not exist");
  }
  if (!fs::is_directory(dir, ec)) {
    throw InputError(output + ": " + dir.string() + " is not a folder, expected an output folder");
  }
  if (access(dir.c_str(), W_OK) != 0) {
    throw InputError(output + ": output folder " + dir.string() + " is not writable");
  }
}

}  // namespace

double EnclosedOffsetM(double sample_spacing_m) { return std::max(0.05, 0.05 * sample_spacing_m); }
double CrackGapM(double sample_spacing_m) { return 0.25 * sample_spacing_m; }

StageInfo SurfaceStageInfo() {
  return {"viewtour-surface", "0.7.0",
          "mesh file -> cleaned mesh and Poisson-disk surface samples (surface.h5)"};
}

void DeclareSurfaceOptions(Options& o) {
  o.AddInput("mesh", "input mesh: OBJ, PLY, STL, OFF, glTF/GLB, FBX, COLLADA, CityJSON or "
                     "CityGML; or a folder, a glob, or a comma-separated list (one scene)");
  o.AddOutput("output surface.h5");
  o.AddDouble("sample_spacing", 1.0, 0.01, 1000,
              "Poisson-disk spacing in metres: no two samples closer than this");
  o.AddString("up_axis", "auto", {"auto", "z", "y"},
              "source up axis; auto = what the format declares, else a geometric guess "
              "(refused with exit 2 when the geometry is ambiguous)");
  o.AddDouble("scale", 1.0, 1e-6, 1e6, "scale factor after the file's own units");
  o.AddString("crs", "", {}, "CRS of the source coordinates (e.g. EPSG:28992); '' = the file's");
  o.AddJson("lod", "highest",
            "CityJSON level of detail: highest, or a LoD number such as 2.2 (highest not above it)");
  o.AddString("ground", "include", {"include", "exclude"},
              "exclude: no samples on ground/terrain faces (they stay in the mesh)");
  o.AddDouble("merge_tolerance", 0.001, 0, 10, "vertices closer than this (m) are merged");
  o.AddDouble("downward_cutoff_deg", 10, 0, 90,
              "no samples where the normal is within this angle of straight down");
  o.AddInt("seed", 1, 0, 4294967295.0, "random seed of the sampling");
  o.AddString("enclosed_samples", "drop", {"drop", "keep"},
              "drop: no samples on surfaces the model encloses (inside a closed part, or on a "
              "face coincident with an opposite one: party walls), which no camera can see");
  o.AddString("buried_samples", "drop", {"drop", "keep"},
              "drop: no samples buried under the terrain or a building's base (a ray straight "
              "up meets a ground-tagged face from below, or a downward ground face within 1 m)");
  o.AddString("ground_source", "auto", {"auto", "labels", "geometry"},
              "which faces are ground: labels (CityJSON types/semantics, object names), geometry "
              "(a terrain model from the lowest surfaces), auto = labels when the mesh has any, "
              "else geometry");
  o.AddDouble("normal_radius", 1.0, 0, 100,
              "sample normals are averaged over the faces within this many sample_spacing of the "
              "sample (same side of a crease); 0 = the sample's own face normal");
  AddCommonOptions(o);
}

SurfaceOptions SurfaceOptionsFrom(const Options& o) {
  SurfaceOptions s;
  s.sample_spacing_m = o.GetDouble("sample_spacing");
  s.up_axis = o.GetString("up_axis");
  s.scale = o.GetDouble("scale");
  s.crs = o.GetString("crs");
  const nlohmann::json& lod = o.Get("lod");
  s.lod = lod.is_string() ? lod.get<std::string>() : lod.dump();
  if (s.lod != "highest") {
    char* end = nullptr;
    double v = std::strtod(s.lod.c_str(), &end);
    if (s.lod.empty() || *end != '\0' || !(v >= 0)) {
      throw UsageError("--lod: '" + s.lod + "' is not 'highest' or a LoD number like 2.2");
    }
  }
  s.exclude_ground = o.GetString("ground") == "exclude";
  s.merge_tolerance_m = o.GetDouble("merge_tolerance");
  s.downward_cutoff_deg = o.GetDouble("downward_cutoff_deg");
  s.seed = static_cast<uint64_t>(o.GetInt("seed"));
  s.drop_enclosed = o.GetString("enclosed_samples") == "drop";
  s.drop_buried = o.GetString("buried_samples") == "drop";
  s.ground_source = o.GetString("ground_source");
  s.normal_radius = o.GetDouble("normal_radius");
  return s;
}

SurfaceData RunSurface(const SurfaceOptions& opt, const std::string& mesh_path) {
  auto t0 = std::chrono::steady_clock::now();
  const std::vector<std::string> files = ExpandMeshSpec(mesh_path);
  MeshSoup mesh = ReadMeshes(files, opt.lod, !opt.crs.empty(), opt.up_axis != "auto");
  SurfaceData out;
  out.stats = mesh.stats;
  out.stats["faces_read"] = static_cast<double>(mesh.num_faces());
  out.stats["vertices_read"] = static_cast<double>(mesh.num_vertices());

  // Up axis: the option, else the format's declaration, else the guess.
  UpAxis up = mesh.declared_up;
  std::string how = "declared by the format";
  if (opt.up_axis == "z") up = UpAxis::kZ, how = "up_axis option";
  else if (opt.up_axis == "y") up = UpAxis::kY, how = "up_axis option";
  else if (up == UpAxis::kUnknown) {
    UpAxisGuess g = GuessUpAxis(mesh);
    if (g.axis == UpAxis::kUnknown) {
      throw UsageError(mesh_path + ": cannot tell the up axis from the geometry (" + g.evidence +
                       "); set --up_axis z or y");
    }
    if (g.axis == UpAxis::kX) {
      throw UsageError(mesh_path + ": the geometry says the source X axis points up (" +
                       g.evidence + "); up_axis takes z or y: rotate the file, or set --up_axis "
                       "to override the guess");
    }
    up = g.axis, how = "guessed from the geometry: " + g.evidence;
  }
  spdlog::info("{}: {} {} vertices, {} faces; up axis {} ({})", mesh_path, mesh.format,
               mesh.num_vertices(), mesh.num_faces(), AxisName(up), how);
  ToZUp(up, &mesh.vertices);
  out.stats["source_up_axis"] = up == UpAxis::kX ? 0 : up == UpAxis::kY ? 1 : 2;
  if (opt.scale != 1.0)
    for (double& x : mesh.vertices) x *= opt.scale;
  out.stats["frame_warnings"] = WarnAboutFrame(mesh_path, mesh);

  out.crs = NormalizeCrs(opt.crs.empty() ? mesh.crs : opt.crs);

  // Re-centre on a round-number point near the bounding-box minimum.
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  for (size_t i = 0; i < mesh.num_vertices(); ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], mesh.vertices[3 * i + a]);
      hi[a] = std::max(hi[a], mesh.vertices[3 * i + a]);
    }
  // (1e-9: a minimum of -1e-15 still gives origin 0, not -100.)
  for (int a = 0; a < 3; ++a) out.origin[a] = std::floor(lo[a] / kOriginStepM + 1e-9) * kOriginStepM;
  for (size_t i = 0; i < mesh.num_vertices(); ++i)
    for (int a = 0; a < 3; ++a) mesh.vertices[3 * i + a] -= out.origin[a];
  for (int a = 0; a < 3; ++a) out.stats[std::string("extent_") + "xyz"[a] + "_m"] = hi[a] - lo[a];

  CleanMesh(&mesh, opt.merge_tolerance_m, &out.stats);
  if (mesh.num_faces() == 0) {
    throw InputError(mesh_path + ": no faces are left after removing degenerate ones, expected "
                     "a surface with area");
  }

  // Ground without labels (docs/surface.md): a geometric terrain classification.
  bool geometric_terrain = false;  // unlabelled and the classification found a terrain
  {
    const size_t labelled = static_cast<size_t>(
        std::count_if(mesh.face_ground.begin(), mesh.face_ground.end(), [](uint8_t g) { return g != 0; }));
    const bool geometric = opt.ground_source == "geometry" ||
                           (opt.ground_source == "auto" && labelled == 0);
    out.stats["ground_faces_labelled"] = static_cast<double>(labelled);
    out.stats["ground_geometric"] = geometric ? 1 : 0;
    if (geometric) {
      auto g0 = std::chrono::steady_clock::now();
      GroundClassResult gc = ClassifyGround(mesh.vertices, mesh.faces);
      mesh.face_ground = std::move(gc.ground);
      out.stats["ground_faces_geometric"] = static_cast<double>(gc.tagged);
      geometric_terrain = gc.tagged > 0 && !gc.rejected;
      out.stats["ground_cell_m"] = gc.cell_m;
      double gs = std::chrono::duration<double>(std::chrono::steady_clock::now() - g0).count();
      out.stats["ground_seconds"] = RecordedSeconds(gs);
      out.stats["ground_faces_grown"] = static_cast<double>(gc.grown);
      out.stats["ground_plan_share"] = gc.plan_share;
      spdlog::info("ground faces: {} of {} (geometric, {} of them by their patch; {} labelled; "
                   "{} of {} cells of {:.2f} m on the terrain; tags cover {:.1f}% of the plan{}) "
                   "in {:.2f} s",
                   gc.tagged, mesh.num_faces(), gc.grown, labelled, gc.ground_cells, gc.cells,
                   gc.cell_m, 100 * gc.plan_share,
                   gc.rejected ? ", under 5%: no terrain, none kept" : "", gs);
    } else {
      out.stats["ground_faces_geometric"] = 0;
      spdlog::info("ground faces: {} of {} (labels)", labelled, mesh.num_faces());
    }
  }

  // Which faces may carry samples.
  const size_t nf = mesh.num_faces();
  std::vector<float> face_normal(3 * nf);
  std::vector<uint8_t> eligible(nf, 1);
  const double down_limit = -std::cos(opt.downward_cutoff_deg * kPi / 180);
  size_t downward = 0, ground_faces = 0, ground_skipped = 0;
  double area = 0;
  for (size_t f = 0; f < nf; ++f) {
    const std::array<double, 3> n = FaceCross(mesh, f);
    double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    area += len / 2;
    for (int k = 0; k < 3; ++k) face_normal[3 * f + k] = static_cast<float>(n[k] / len);
    if (mesh.face_ground[f]) ++ground_faces;
    if (n[2] / len < down_limit) {
      eligible[f] = 0;
      ++downward;
    } else if (opt.exclude_ground && mesh.face_ground[f]) {
      eligible[f] = 0;
      ++ground_skipped;
    }
  }
  out.stats["surface_area_m2"] = area;
  out.stats["ground_faces"] = static_cast<double>(ground_faces);
  out.stats["faces_downward_unsampled"] = static_cast<double>(downward);
  out.stats["faces_ground_unsampled"] = static_cast<double>(ground_skipped);

  auto t1 = std::chrono::steady_clock::now();
  PoissonOptions po;
  po.spacing_m = opt.sample_spacing_m;
  po.seed = opt.seed;
  PoissonResult samples = PoissonDiskSample(mesh.vertices, mesh.faces, eligible, po);
  auto t2 = std::chrono::steady_clock::now();
  double sample_s = std::chrono::duration<double>(t2 - t1).count();
  const size_t sampled = samples.face.size();
  std::vector<float> sample_normal(3 * sampled);
  for (size_t s = 0; s < sampled; ++s)
    for (int k = 0; k < 3; ++k) sample_normal[3 * s + k] = face_normal[3 * samples.face[s] + k];

  // Removes the samples with drop[s] != 0, keeping the order of the others.
  auto drop_marked = [&](const std::vector<uint8_t>& drop) {
    size_t k = 0;
    for (size_t s = 0; s < samples.face.size(); ++s) {
      if (drop[s]) continue;
      for (int a = 0; a < 3; ++a) {
        samples.points[3 * k + a] = samples.points[3 * s + a];
        sample_normal[3 * k + a] = sample_normal[3 * s + a];
      }
      samples.face[k++] = samples.face[s];
    }
    samples.points.resize(3 * k);
    sample_normal.resize(3 * k);
    samples.face.resize(k);
  };

  // Samples on surfaces enclosed by a closed component (docs/surface.md).
  size_t enclosed = 0, enclosed_tested = 0, coincident_only = 0, soup_enclosed = 0, crack_enclosed = 0;
  double enclosed_s = 0;
  if (opt.drop_enclosed) {
    auto e0 = std::chrono::steady_clock::now();
    EnclosedSamplesResult er =
        FindEnclosedSamples(mesh.vertices, mesh.faces, mesh.face_component,
                            mesh.component_closed, samples.points, sample_normal,
                            EnclosedOffsetM(opt.sample_spacing_m));
    uint64_t coincident_faces = 0;
    std::vector<uint8_t> coincident =
        FindCoincidentSamples(mesh.vertices, mesh.faces, mesh.face_component, samples.points,
                              samples.face, EnclosedOffsetM(opt.sample_spacing_m),
                              &coincident_faces);
    // Faces whose opposite-wound twin the cleaning removed are coincident with it too.
    for (size_t s = 0; s < sampled; ++s)
      if ((coincident[s] || mesh.face_opposite_duplicate[samples.face[s]]) && !er.enclosed[s])
        er.enclosed[s] = 1, ++coincident_only;
    // A reconstructed scene (issue 13): no labels, a terrain found by the geometric
    // classification, and most faces in no closed component, so the per-component test has
    // little to test against: the whole-mesh parity vote of rising rays (docs/surface.md).
    size_t closed_faces = 0;
    for (size_t f = 0; f < nf; ++f) closed_faces += mesh.component_closed[mesh.face_component[f]] != 0;
    const double closed_share = nf ? double(closed_faces) / nf : 1.0;
    out.stats["closed_face_share"] = closed_share;
    const bool soup = geometric_terrain && closed_share < kSoupClosedShare;
    if (soup) {
      std::vector<uint8_t> soup = FindSoupEnclosedSamples(mesh.vertices, mesh.faces, mesh.face_ground, samples.points,
                                                          sample_normal, er.enclosed,
                                                          EnclosedOffsetM(opt.sample_spacing_m));
      for (size_t s = 0; s < sampled; ++s)
        if (soup[s]) er.enclosed[s] = 1, ++soup_enclosed;
      std::vector<uint8_t> crack = FindCrackSamples(mesh.vertices, mesh.faces, samples.points, sample_normal,
                                                    er.enclosed, CrackGapM(opt.sample_spacing_m));
      for (size_t s = 0; s < sampled; ++s)
        if (crack[s]) er.enclosed[s] = 1, ++crack_enclosed;
    }
    out.stats["enclosed_samples_crack"] = static_cast<double>(crack_enclosed);
    out.stats["enclosed_samples_soup"] = static_cast<double>(soup_enclosed);
    enclosed = er.enclosed_count + coincident_only + soup_enclosed + crack_enclosed;
    enclosed_tested = er.tested;
    out.stats["coincident_faces"] = static_cast<double>(coincident_faces);
    drop_marked(er.enclosed);
    enclosed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - e0).count();
    spdlog::info("enclosed samples: {} of {} dropped ({} inside a closed part of {} ray-tested, "
                 "{} more on faces coincident with an opposite face, {} more inside the soup by the "
                 "rising-ray vote{}; offset {} m) in {:.2f} s",
                 enclosed, sampled, er.enclosed_count, enclosed_tested, coincident_only, soup_enclosed,
                 soup ? fmt::format(", {} more in cracks narrower than {} m; a reconstructed scene: {:.1f}% "
                                    "of the faces in closed parts",
                                    crack_enclosed, CrackGapM(opt.sample_spacing_m), 100 * closed_share)
                      : fmt::format(", not run: {}", geometric_terrain ? "most faces in closed parts"
                                                                       : "labelled ground or no terrain"),
                 EnclosedOffsetM(opt.sample_spacing_m), enclosed_s);
  }
  out.stats["enclosed_samples_dropped"] = static_cast<double>(enclosed);
  out.stats["enclosed_samples_tested"] = static_cast<double>(enclosed_tested);
  out.stats["enclosed_samples_coincident"] = static_cast<double>(coincident_only);
  out.stats["enclosed_seconds"] = RecordedSeconds(enclosed_s);

  // Samples buried under a ground-tagged face (docs/surface.md); no rays without ground faces.
  size_t buried = 0;
  if (opt.drop_buried && ground_faces > 0) {
    auto b0 = std::chrono::steady_clock::now();
    const size_t before = samples.face.size();
    std::vector<uint8_t> marked = FindBuriedSamples(mesh.vertices, mesh.faces, mesh.face_ground,
                                                    samples.points, sample_normal, kBuriedOffsetM,
                                                    kBuriedBaseReachM);
    for (uint8_t b : marked) buried += b;
    drop_marked(marked);
    spdlog::info("buried samples: {} of {} dropped (under a ground-tagged face) in {:.2f} s",
                 buried, before,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - b0).count());
  }
  out.stats["buried_samples_dropped"] = static_cast<double>(buried);

  // Sample normals from the surface around each sample (docs/surface.md).
  double normal_radius_m = opt.normal_radius * opt.sample_spacing_m;
  {
    auto n0 = std::chrono::steady_clock::now();
    SampleNormalsResult sn = SmoothSampleNormals(mesh.vertices, mesh.faces, face_normal,
                                                 samples.points, samples.face, normal_radius_m);
    sample_normal = std::move(sn.normals);
    // SPEC §2.1's downward rule on the final normal: a sample on a jittered sliver of a floor
    // has the floor's normal now, and goes like the floor's own samples would.
    std::vector<uint8_t> down(samples.face.size(), 0);
    size_t downward_samples = 0;
    for (size_t s = 0; s < samples.face.size(); ++s)
      if (sample_normal[3 * s + 2] < down_limit) down[s] = 1, ++downward_samples;
    if (downward_samples > 0) drop_marked(down);
    out.stats["normals_downward_dropped"] = static_cast<double>(downward_samples);
    double ns = std::chrono::duration<double>(std::chrono::steady_clock::now() - n0).count();
    out.stats["normal_radius_m"] = normal_radius_m;
    out.stats["normals_changed"] = static_cast<double>(sn.changed);
    out.stats["normals_mean_change_deg"] = sn.mean_change_deg;
    out.stats["normals_seconds"] = RecordedSeconds(ns);
    spdlog::info("sample normals over {} m: {} of {} moved by more than 1 deg (mean {:.2f} deg), "
                 "{} pointing down dropped, in {:.2f} s", normal_radius_m, sn.changed,
                 samples.face.size() + downward_samples, sn.mean_change_deg, downward_samples, ns);
  }
  const size_t m = samples.face.size();
  out.stats["sampled_area_m2"] = samples.area_m2;
  out.stats["candidates"] = static_cast<double>(samples.candidates);
  out.stats["fill_candidates"] = static_cast<double>(samples.fill_candidates);
  out.stats["samples"] = static_cast<double>(m);
  out.stats["samples_per_m2"] = samples.area_m2 > 0 ? m / samples.area_m2 : 0;
  out.stats["sampling_seconds"] = RecordedSeconds(sample_s);
  out.stats["load_clean_seconds"] =
      RecordedSeconds(std::chrono::duration<double>(t1 - t0).count());
  spdlog::info("{} faces ({} open edges, {} non-manifold edges), area {:.0f} m2; {} samples at "
               "{} m from {} candidates in {:.2f} s",
               nf, out.stats["open_edges"], out.stats["non_manifold_edges"], area, m,
               opt.sample_spacing_m, samples.candidates + samples.fill_candidates, sample_s);
  if (m == 0) {
    spdlog::warn("{}: no samples (every face is downward-facing or excluded ground)", mesh_path);
  }

  out.vertices = std::move(mesh.vertices);
  out.faces = std::move(mesh.faces);
  out.face_ground = std::move(mesh.face_ground);
  out.points = std::move(samples.points);
  out.sample_face = std::move(samples.face);
  out.normals = std::move(sample_normal);
  out.sample_spacing = opt.sample_spacing_m;
  spdlog::debug("stats: {}", nlohmann::json(out.stats).dump());
  return out;
}

void RunSurfaceStage(const Options& options) {
  SurfaceOptions opt = SurfaceOptionsFrom(options);
  const std::string mesh_path = options.GetString("mesh");
  const std::string output = options.GetString("output");
  CheckOutputWritable(output);
  SurfaceData data = RunSurface(opt, mesh_path);
  ArtifactHeader header;
  header.producer = Producer(SurfaceStageInfo());
  header.params = options.OutputParams();
  header.inputs = nlohmann::json::array();
  for (const std::string& f : ExpandMeshSpec(mesh_path)) header.inputs.push_back(InputEntry("mesh", f));
  WriteSurface(output, header, data);
  spdlog::info("wrote {} ({} vertices, {} faces, {} samples)", output, data.num_vertices(),
               data.num_faces(), data.num_samples());
}

}  // namespace viewtour
