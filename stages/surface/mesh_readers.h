// Mesh readers: CityJSON natively, everything else through assimp.
#pragma once

#include <string>
#include <vector>

#include "stages/surface/mesh_soup.h"

namespace viewtour {

// Reads `path` by its content/extension: CityJSON (.json, .city.json, or JSON text whose
// "type" is "CityJSON") natively, OBJ/PLY/STL/OFF/glTF/GLB/FBX/COLLADA through assimp.
// `lod`: "highest" or a LoD number ("2", "2.2"); only CityJSON uses it. Throws InputError
// naming the file for unreadable, empty, faceless or non-finite input.
MeshSoup ReadMesh(const std::string& path, const std::string& lod);

// CityJSON 1.0/1.1/2.0: vertex transform, MultiSurface, CompositeSurface, Solid, MultiSolid,
// CompositeSolid and GeometryInstance; polygons with holes triangulated; per object the
// highest LoD, or with `lod` the highest LoD not above it. Ground/terrain objects and
// ground-like semantic surfaces set face_ground. Up axis: Z.
MeshSoup ReadCityJson(const std::string& path, const std::string& lod);

// OBJ in double precision: v, f (v, v/t, v//n, v/t/n, negative indices), o, g, usemtl;
// polygons of more than three corners triangulated. One part per (object, group, material);
// objects or groups named like ground/terrain (GroundName) set face_ground.
MeshSoup ReadObj(const std::string& path);

// PLY (ascii, binary little and big endian) in double precision: element vertex x, y, z of
// any scalar type, element face with a vertex_indices (or vertex_index) list; other elements
// and properties skipped.
MeshSoup ReadPly(const std::string& path);

// CityGML 1.0 / 2.0 (.gml, .xml, .gml.gz; citygml_reader.cpp): every city object's polygons
// (gml:Polygon, Triangle, Rectangle with holes; OrientableSurface, xlink:href references) of
// its highest LoD, or with `lod` the highest not above it; BuildingPart is an object of its
// own. GroundSurface and other ground-like semantic surfaces, TINRelief and other ground
// objects set face_ground. crs from srsName; appearance ignored; up axis Z.
MeshSoup ReadCityGml(const std::string& path, const std::string& lod);

// True for .gml / .gml.gz / .xml (or .gz) files whose XML root is a CityGML CityModel.
bool LooksLikeCityGml(const std::string& path);

// True when a mesh / node / group name marks ground or terrain: it contains ground, terrain,
// tinrelief, landuse, road, waterbody or plantcover (any case).
bool GroundName(const std::string& name);

// ReadWithAssimp warns when half the spacing of single-precision floats at the largest
// |coordinate| (what assimp's float coordinates can be off by) reaches this: from 16,384 m on.
constexpr double kPrecisionWarnM = 0.0005;

// assimp: node transforms applied (winding reversed under a negative determinant), COLLADA
// <unit> applied and its <up_axis> reported as declared_up, glTF declared Y-up, FBX unit and
// UpAxis from its metadata. Meshes or nodes named like ground/terrain set face_ground.
MeshSoup ReadWithAssimp(const std::string& path);

// "https://www.opengis.net/def/crs/EPSG/0/7415", "urn:ogc:def:crs:EPSG::7415",
// "EPSG:7415" -> "EPSG:7415"; compound "urn:ogc:def:crs,crs:EPSG::25832,crs:EPSG::7837" and
// "EPSG:25832 + 7837" -> "EPSG:25832+7837" (PROJ's spelling); anything else is returned trimmed.
std::string NormalizeCrs(const std::string& crs);

// Reads several files (ExpandMeshSpec's list) as one scene: vertices, faces and parts
// appended in order, counts in `stats` added up (lod_min / lod_max: min / max), stat `files`.
// One frame is required: every file that names a CRS must name the same one (else an
// InputError naming the odd file), and a file naming none beside files naming one is an
// InputError unless `crs_given`; declared up axes must agree unless `up_given`.
MeshSoup ReadMeshes(const std::vector<std::string>& files, const std::string& lod,
                    bool crs_given, bool up_given);

// The up-axis guess for formats that declare none (docs/surface.md, "Up axis"). Signed
// evidence for each source axis a in X, Y, Z:
// - sloped faces (0.2 < |n·a| < 0.98, at least kTiltedShareMin of the area): tilt[a] = (area
//   facing +a − area facing −a) / their area. Pitched roofs face up and almost nothing slopes
//   down, while on a horizontal axis roof slopes and walls of either sign cancel; measured on
//   every shared building OBJ: +0.92..+1.00 on the up axis, |tilt| <= 0.05 on the others. Votes
//   for a when tilt[a] >= 0.5 and |tilt| <= 0.25 on both other axes.
// - net[a] = (area with n·a > 0.2 − area with n·a < −0.2) / total area: open meshes with flat
//   roofs and terrain (a closed solid's floors cancel its roofs). Votes for a when net[a] >=
//   0.05 and >= 2 × |net| on both other axes.
// - extent: votes for a when extent[a] <= 0.5 × both other extents (a city is far wider than
//   tall).
// The face vote is the sloped-face vote, else the net vote. The axis is what the votes say
// (agreeing, or the only vote); no vote, or votes for different axes, give kUnknown.
constexpr double kTiltedShareMin = 0.002;
struct UpAxisGuess {
  UpAxis axis = UpAxis::kUnknown;
  double extent[3] = {0, 0, 0};
  double net[3] = {0, 0, 0};
  double tilt[3] = {0, 0, 0};
  UpAxis face_vote = UpAxis::kUnknown, extent_vote = UpAxis::kUnknown;
  std::string evidence;  // one line for the log and the refusal
};
UpAxisGuess GuessUpAxis(const MeshSoup& mesh);

// Warnings for frames that look wrong after the up axis and scale are applied (vertices
// Z-up): a scene taller than wide, taller than 1,000 m, or wider than 100 km (centimetres or
// millimetres?) gets one line naming --up_axis / --scale. Returns the number of warnings.
int WarnAboutFrame(const std::string& what, const MeshSoup& mesh);

}  // namespace viewtour
