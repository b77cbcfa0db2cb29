// The triangle soup every reader produces and the cleaning step consumes.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace viewtour {

// Which source axis points up. kUnknown: the format does not say (OBJ, PLY, STL, OFF).
enum class UpAxis { kUnknown, kX, kY, kZ };

struct MeshSoup {
  std::vector<double> vertices;       // V by 3, metres, in the file's own frame after its
                                      // node transforms and units
  std::vector<uint32_t> faces;        // F by 3, counter-clockwise seen from outside when known
  std::vector<uint8_t> face_ground;   // F, 1 = ground / terrain face
  std::vector<uint32_t> face_part;    // F, source part (assimp mesh instance); empty = one part
  // Set by CleanMesh: connected component of each face (F) and, per component, 1 iff it is
  // closed (no open edge after orientation).
  std::vector<uint32_t> face_component;
  std::vector<uint8_t> component_closed;
  // Set by CleanMesh: 1 iff the face had a duplicate with the opposite winding (dropped), i.e.
  // it was the shared wall of two touching solids modelled with the same triangles.
  std::vector<uint8_t> face_opposite_duplicate;
  std::string crs;                    // as written in the file ("" when it names none)
  UpAxis declared_up = UpAxis::kUnknown;  // the up axis the format declares
  std::string format;                 // "cityjson", "obj", "collada", ...
  std::map<std::string, double> stats;    // reader figures (objects, polygons, lod, ...)

  size_t num_vertices() const { return vertices.size() / 3; }
  size_t num_faces() const { return faces.size() / 3; }
};

// (b − a) × (c − a) of face f: along the face normal (by its winding), length = 2 × area.
inline std::array<double, 3> FaceCross(const MeshSoup& mesh, size_t f) {
  const double* a = &mesh.vertices[3 * mesh.faces[3 * f]];
  const double* b = &mesh.vertices[3 * mesh.faces[3 * f + 1]];
  const double* c = &mesh.vertices[3 * mesh.faces[3 * f + 2]];
  double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  return {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
}

}  // namespace viewtour
