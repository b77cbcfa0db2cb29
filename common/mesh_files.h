// Several mesh files per dataset (issue 14): the surface stage's --mesh and the runner's
// `mesh:` name one file, a folder, a glob, or a comma-separated list of those.
#pragma once

#include <string>
#include <vector>

namespace viewtour {

// Expands a mesh specification into the files it names, in order:
// - a path that exists as a file is that file (even when it contains a comma or '*');
// - an existing folder is every regular file in it (not recursive; links followed) whose name
//   ends in a mesh extension (.obj .ply .stl .off .gltf .glb .fbx .dae .zae .json .cityjson
//   .gml .xml, each optionally .gz), sorted by name; InputError when it holds none, or holds
//   files of two extensions (naming the first odd file);
// - a pattern with * ? or [ is expanded by glob(3), sorted; InputError when nothing matches;
// - otherwise, text with commas is split and each item expanded as above;
// - anything else is returned as is (the reader then names the missing file).
// Duplicates are dropped (first kept).
std::vector<std::string> ExpandMeshSpec(const std::string& spec);

// The items joined with commas: the inverse of the list rule, for passing lists on.
std::string JoinMeshSpec(const std::vector<std::string>& items);

}  // namespace viewtour
