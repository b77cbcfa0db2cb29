// The triangle soup every reader produces and the cleaning step consumes.
#pragma once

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

}  // namespace viewtour
