// Mesh readers: CityJSON natively, everything else through assimp.
#pragma once

#include <string>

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

// assimp: node transforms applied (winding reversed under a negative determinant), COLLADA
// <unit> applied and its <up_axis> reported as declared_up, glTF declared Y-up, FBX unit and
// UpAxis from its metadata. Meshes or nodes named like ground/terrain set face_ground.
MeshSoup ReadWithAssimp(const std::string& path);

// "https://www.opengis.net/def/crs/EPSG/0/7415", "urn:ogc:def:crs:EPSG::7415",
// "EPSG:7415" -> "EPSG:7415"; anything else is returned trimmed.
std::string NormalizeCrs(const std::string& crs);

// The up-axis guess for formats that do not declare one (docs/surface.md): for the Y and Z
// candidates, score = area of faces nearly perpendicular to the axis (|n·a| > 0.98: floors,
// flat roofs, terrain) + 3 × (area tilted towards +a − area tilted towards −a, for
// 0.2 < |n·a| < 0.98: pitched roofs face up). Y wins only with a strictly higher score.
UpAxis GuessUpAxis(const MeshSoup& mesh);

}  // namespace viewtour
