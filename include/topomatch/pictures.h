// topomatch/pictures.h — files to look at a match with (MeshLab, Blender, Houdini).
//
// writePictures() puts into a directory:
//   source_level.ply, target_level.ply   the selected level surfaces (when levels were used)
//   source_colored.ply, target_colored.ply  the input meshes with per-vertex colours: the
//       target coloured by position in its bounding box, each source vertex by the colour of
//       its image, so corresponding points share a colour
//   matches.ply, matches.obj   both coloured meshes side by side (the target moved along +x)
//       and one line segment per matched sample pair (PLY edges / OBJ `l` lines)
// Every file is written atomically.
//
//   topomatch::writePictures("out/", source, target, result.dense, result.source_samples,
//                            result.target_samples, &result.source_surface, &result.target_surface);
#pragma once

#include "topomatch/mesh.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace topomatch {

using Color = std::array<std::uint8_t, 3>;

/// A smooth colour per vertex from its position in the mesh's bounding box.
std::vector<Color> positionColors(const Mesh& mesh);

/// colors[map[v]] for every source vertex v (grey where map[v] < 0).
std::vector<Color> pulledColors(const std::vector<int>& map, const std::vector<Color>& targetColors);

struct SideBySide {
    Mesh mesh;
    std::vector<Color> colors;
    std::vector<std::array<int, 2>> segments;
};

/// Both meshes in one, the second moved along +x clear of the first, with a segment for each
/// pair (a[k] of the first, b[k] of the second).
SideBySide sideBySide(const Mesh& first, const std::vector<Color>& firstColors, const Mesh& second,
                      const std::vector<Color>& secondColors, const std::vector<int>& a, const std::vector<int>& b);

/// The paths of every file writePictures() may write into `directory` (to check them up front).
std::vector<std::string> pictureFiles(const std::string& directory);

/// The files listed above; level surfaces are written when given (non-null, non-empty).
void writePictures(const std::string& directory, const Mesh& source, const Mesh& target, const std::vector<int>& dense,
                   const std::vector<int>& sourceSamples, const std::vector<int>& targetSamples,
                   const Mesh* sourceLevel = nullptr, const Mesh* targetLevel = nullptr);

} // namespace topomatch
