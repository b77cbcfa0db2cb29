// Samples on surfaces the model encloses (shared walls of touching solids, walls facing into a
// neighbour, roof parts under another solid): no camera can see them, so the stage drops them
// (option enclosed_samples, docs/surface.md).
#pragma once

#include <cstdint>
#include <vector>

namespace viewtour {

struct EnclosedSamplesResult {
  std::vector<uint8_t> enclosed;  // m, 1 = the sample's offset point is inside a closed component
  uint64_t tested = 0;            // samples that passed the bounding-box pre-filter (ray-tested)
  uint64_t enclosed_count = 0;    // samples with enclosed = 1
};

// A sample s is enclosed iff q = points[s] + offset_m * normals[s] lies inside some closed
// component of the mesh: component_closed[face_component[f]] != 0 for its faces. "Inside" is
// decided per component (the parity of that component's triangles crossed by a ray from q, a
// majority over three fixed directions), so coincident faces of touching solids and open parts
// (terrain) do not disturb it. Only components whose bounding box contains q are ray-tested
// (a 2D grid of their boxes is the pre-filter). vertices: V by 3, faces: F by 3, local frame;
// points / normals: m by 3. Parallel (TBB), the result does not depend on the thread count.
EnclosedSamplesResult FindEnclosedSamples(const std::vector<double>& vertices,
                                          const std::vector<uint32_t>& faces,
                                          const std::vector<uint32_t>& face_component,
                                          const std::vector<uint8_t>& component_closed,
                                          const std::vector<double>& points,
                                          const std::vector<float>& normals, double offset_m);

// The soup rule (issue 13): a reconstructed mesh is one soup whose touching buildings are
// neither separate nor closed components (holes, jitter, welded shared corners), so the rule
// above has nothing to test against. Sample s (with skip[s] == 0) is marked iff
// q = points[s] + offset_m * normals[s] has an odd number of the mesh's triangles crossed (each
// triangle counted once, every face not tagged ground: face_ground[f] == 0) along at least kSoupVotesNeeded of the
// kSoupDirections fixed directions, all rising 35 to 62 degrees above the horizon: a
// union of closed solids gives an odd count from inside whatever touches or interpenetrates;
// the terrain sheet is left out (a point under it is the buried rule's), and rising rays stay
// clear of untagged terrain below; the vote tolerates a ray through a
// hole or along an edge. Parallel (TBB), deterministic.
constexpr int kSoupDirections = 5;
constexpr int kSoupVotesNeeded = 4;
std::vector<uint8_t> FindSoupEnclosedSamples(const std::vector<double>& vertices,
                                             const std::vector<uint32_t>& faces,
                                             const std::vector<uint8_t>& face_ground,
                                             const std::vector<double>& points,
                                             const std::vector<float>& normals,
                                             const std::vector<uint8_t>& skip, double offset_m);

// Samples in a crack of a reconstructed scene (docs/surface.md, "Cracks"): a sample at p with
// unit normal n is marked iff each of kCrackRays rays from p + 0.01 m·n (along n, and tilted
// kCrackTiltDeg off it towards four azimuths) meets a face that faces back at it (its normal
// n' with n·n' < -0.3) within gap_m / cos(tilt): the sample faces another surface closer than
// gap_m all round (the two jittered sides of a party wall, a wall facing a neighbour a few
// centimetres away), so no line of sight within the incidence cone leaves the crack except
// within a few gap widths of its mouth. Faces facing the same way as the sample in front of
// it (the jitter's bumps) are passed through. Parallel (TBB), deterministic.
constexpr int kCrackRays = 5;
constexpr double kCrackTiltDeg = 45;
std::vector<uint8_t> FindCrackSamples(const std::vector<double>& vertices,
                                      const std::vector<uint32_t>& faces,
                                      const std::vector<double>& points,
                                      const std::vector<float>& normals,
                                      const std::vector<uint8_t>& skip, double gap_m);

// Samples on a face coincident with an opposite-facing face of another component (the two
// sides of a party wall when the touching solids are not closed components, e.g. because they
// share vertices and the orientation step split them at the non-manifold edges): sample s on
// face sample_face[s] is marked iff some face g of another component has a unit normal within
// ~10° of the opposite one (n_f · n_g < −0.985), the sample lies within offset_m of g's plane
// and its projection on that plane lies in g (1 mm tolerance).
// Only faces whose three corners lie within offset_m of such a face's plane are looked at.
// `faces_flagged` (optional): faces that passed that pre-filter. Parallel, deterministic.
std::vector<uint8_t> FindCoincidentSamples(const std::vector<double>& vertices,
                                           const std::vector<uint32_t>& faces,
                                           const std::vector<uint32_t>& face_component,
                                           const std::vector<double>& points,
                                           const std::vector<uint32_t>& sample_face,
                                           double offset_m, uint64_t* faces_flagged = nullptr);

// Samples buried under the terrain (or under a building's base), which no viewpoint above
// ground can see: sample s is marked iff the ray straight up (+z) from
// q = points[s] + offset_m * normals[s] first meets a ground-tagged face (face_ground[f] != 0;
// other faces are not in the ray scene) that either faces up (its normal from the vertex
// winding, (b − a) × (c − a), has z > 0: q is under the terrain's surface) or faces down (a
// base) at a distance ≤ base_reach_m. Returns m flags (m = points.size() / 3); all 0 when no
// face is ground-tagged (no ray is cast). Parallel (TBB), deterministic.
std::vector<uint8_t> FindBuriedSamples(const std::vector<double>& vertices,
                                       const std::vector<uint32_t>& faces,
                                       const std::vector<uint8_t>& face_ground,
                                       const std::vector<double>& points,
                                       const std::vector<float>& normals, double offset_m = 0.01,
                                       double base_reach_m = 1.0);

}  // namespace viewtour
