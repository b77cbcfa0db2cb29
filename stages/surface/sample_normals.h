// Sample normals from the surface around each sample (issue 13, docs/surface.md "Sample
// normals"): the area-weighted mean of the unit normals of the faces within a radius, limited to
// faces on the sample's own side of a crease, so that a jittered reconstruction gives the normal
// of the wall and not of one small tilted triangle, while clean planar models keep their face
// normals.
#pragma once

#include <cstdint>
#include <vector>

namespace viewtour {

struct SampleNormalsResult {
  std::vector<float> normals;   // m by 3, unit
  uint64_t changed = 0;         // samples whose normal moved by more than 1 degree
  double mean_change_deg = 0;   // mean angle between the face normal and the result
};

// vertices: V by 3, faces: F by 3, face_normal: F by 3 (unit), points: m by 3 with sample_face
// (m). radius <= 0 returns the face normals. Faces count when their nearest point lies within
// `radius` of the sample and their normal is within 45 degrees of the sample's face normal
// (first pass) and then within 25 degrees of the first pass's mean (second pass); weight =
// min(face area, pi radius^2). The same result for any thread count. (The stage then drops
// samples whose normal points down, SPEC §2.1, on this normal.)
SampleNormalsResult SmoothSampleNormals(const std::vector<double>& vertices,
                                        const std::vector<uint32_t>& faces,
                                        const std::vector<float>& face_normal,
                                        const std::vector<double>& points,
                                        const std::vector<uint32_t>& sample_face, double radius);

}  // namespace viewtour
