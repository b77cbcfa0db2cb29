// Triangulation of planar (or nearly planar) 3D polygons with holes, for CityJSON surfaces.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace viewtour {

// rings[0] is the outer ring, rings[1..] holes; each ring lists indices into `vertices`
// (V by 3, flat). Appends triangles (global vertex indices) to `triangles`, oriented like the
// outer ring (counter-clockwise about the ring's Newell normal). Returns false when the
// polygon has no area (nothing appended). Uses a CGAL constrained Delaunay triangulation in
// the polygon's best-fit plane; self-intersecting input falls back to a fan of the outer ring
// (*used_fallback is set).
bool TriangulatePolygon(const std::vector<double>& vertices,
                        const std::vector<std::vector<uint32_t>>& rings,
                        std::vector<uint32_t>* triangles, bool* used_fallback);

}  // namespace viewtour
