// Mesh cleaning (SPEC §2.1) with CGAL Polygon Mesh Processing.
#pragma once

#include <map>
#include <string>

#include "stages/surface/mesh_soup.h"

namespace viewtour {

// Cleans `mesh` in place:
//  1. merges vertices closer than `merge_tolerance_m` (0: exact duplicates only),
//  2. drops degenerate faces (repeated vertex, collinear corners, area below 1e-12 m²),
//  3. drops duplicate faces (same three vertices in any order; the first one is kept),
//  4. drops vertices no face uses,
//  5. orients each connected component consistently (CGAL orient_polygon_soup; points on
//     non-manifold edges/vertices may be duplicated), then outward: closed components by the
//     sign of their volume; open ones by the source winding when at least 75% of their area
//     agrees on it — read through the convention of their source part (face_part): a part
//     whose closed components mostly had negative volume in the source winding is taken as
//     wound inside out — else by a geometric guess (mostly horizontal components face up,
//     others face away from their centroid).
// Open and non-manifold meshes are accepted. Figures go to `stats` (open_edges,
// non_manifold_edges, duplicate_vertices_merged, degenerate_faces_removed, ...).
void CleanMesh(MeshSoup* mesh, double merge_tolerance_m, std::map<std::string, double>* stats);

}  // namespace viewtour
