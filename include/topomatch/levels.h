// topomatch/levels.h — level surfaces of the field and their topology (design §3).
//
// Level t ∈ [0,1] maps to the field value c(t) = vmax·(e^{4t} − 1)/(e^4 − 1). The form at
// level t is {v > c} on the inner side (deflated) and the shape ∪ {v < c} on the outer side
// (inflated); t = 0 is the input surface. extractLevel() meshes the boundary of that form with
// OpenVDB's volumeToMesh (adaptivity 0, quads split along the shorter diagonal, faces turned
// outward) and keeps the largest connected component. sweepLevels() does it for every level,
// in parallel, and records counts, manifoldness and genus.
//
//   topomatch::LevelSweep s = topomatch::sweepLevels(field, {});
//   for (auto& l : s.levels) if (l.manifold) std::cout << l.t << " genus " << l.genus << "\n";
#pragma once

#include "topomatch/defaults.h"
#include "topomatch/mesh.h"

#include <functional>
#include <string>
#include <vector>

namespace topomatch {

struct Field;        // field.h (OpenVDB grids): only referred to here, so users of levels need not include OpenVDB
struct Voxelization; // voxelize.h, likewise

/// c(t) = vmax (e^{4t} - 1) / (e^4 - 1).
double levelValue(double t, double vmax);

/// The levels t = 0, step, 2·step, …, 1 (rounded so that 1 is included).
std::vector<double> levelParameters(double step);

/// The file name a level surface is written under: "level_0.650.ply" for t = 0.65, "ply".
std::string levelFileName(double t, const std::string& extension);

struct LevelInfo {
    double t = 0.0;
    double isovalue = 0.0;         ///< c(t)
    std::size_t vertices = 0;      ///< of the largest component
    std::size_t edges = 0;
    std::size_t faces = 0;
    std::size_t components = 0;    ///< components of the whole level surface
    bool manifold = false;         ///< largest component is a closed 2-manifold
    int genus = -1;                ///< of the largest component; -1 when not manifold
};

struct LevelOptions {
    double step = defaults::step;
    bool keep_surfaces = false;    ///< fill LevelSweep::surfaces
    /// Only the levels first, first+1, …, first+count−1 of levelParameters(step) (a sweep in
    /// pieces, for callers that stop once they have what they need).
    std::size_t first = 0;
    std::size_t count = std::size_t(-1);
    /// Called after each level with (levels done, total), from worker threads one at a time.
    std::function<void(std::size_t, std::size_t)> on_level;
};

struct LevelSweep {
    std::vector<LevelInfo> levels;
    std::vector<Mesh> surfaces;    ///< largest component per level, when asked for
};

/// The level surface at parameter t (largest component); `components` gets the count.
Mesh extractLevel(const Field& field, double t, std::size_t* components = nullptr);

/// Every level with its topology.
LevelSweep sweepLevels(const Field& field, const LevelOptions& options = {});

/// Level t = 0 of either side's field, which is the voxelized input surface itself: known
/// before the field is solved (the figures sweepLevels() gives for t = 0 of the field solved on
/// this voxelization; isovalue 0).
LevelInfo surfaceLevel(const Voxelization& vox);

} // namespace topomatch
