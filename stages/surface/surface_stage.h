// Stage viewtour-surface (SPEC §2.1): mesh file -> cleaned, re-centred mesh + Poisson-disk
// surface samples (surface.h5). docs/surface.md lists the options and the choices made.
#pragma once

#include <cstdint>
#include <string>

#include "common/artifacts.h"
#include "common/options.h"
#include "common/stage_main.h"

namespace viewtour {

struct SurfaceOptions {
  double sample_spacing_m = 1.0;   // Poisson-disk radius r, metres
  std::string up_axis = "auto";    // auto | z | y
  double scale = 1.0;              // applied after the file's units, before re-centring
  std::string crs;                 // "" = the file's own
  std::string lod = "highest";     // "highest" or a LoD number (CityJSON)
  bool exclude_ground = false;     // ground: exclude
  double merge_tolerance_m = 0.001;
  double downward_cutoff_deg = 10;
  uint64_t seed = 1;
  bool drop_enclosed = true;       // enclosed_samples: drop (samples on surfaces no camera sees)
  bool drop_buried = true;         // buried_samples: drop (samples under a ground-tagged face)
  std::string ground_source = "auto";  // auto | labels | geometry
  double normal_radius = 1.0;      // × sample_spacing; 0 = face normals
};

// Offset along the normal of the enclosed-sample test: max(0.05 m, 0.05 × spacing).
double EnclosedOffsetM(double sample_spacing_m);
// The widest crack whose samples a reconstructed scene drops (FindCrackSamples): a quarter of
// the sample spacing (docs/surface.md, "Cracks").
double CrackGapM(double sample_spacing_m);

StageInfo SurfaceStageInfo();
// Declares every option of the stage (including --mesh, --output, --threads, --log_level).
void DeclareSurfaceOptions(Options& options);
// Reads the parsed registry; throws UsageError for values the registry cannot check (lod).
SurfaceOptions SurfaceOptionsFrom(const Options& options);

// Loads, transforms, re-centres, cleans and samples `mesh_path`. Throws InputError for bad
// input files. The result's vertices and samples are in the local frame (source − origin).
SurfaceData RunSurface(const SurfaceOptions& options, const std::string& mesh_path);

// The whole stage behind main(): RunSurface + WriteSurface with the artifact header.
void RunSurfaceStage(const Options& options);

}  // namespace viewtour
