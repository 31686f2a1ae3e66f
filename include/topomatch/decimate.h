// topomatch/decimate.h — a coarser copy of a mesh whose vertices are input vertices.
//
// decimate() collapses edges in order of quadric error (Garland & Heckbert) until
// `targetVertices` remain. Each collapse moves a vertex onto a neighbour and keeps the
// neighbour where it is, so every coarse vertex is an input vertex (`original`), and every
// input vertex has the coarse vertex it was merged into (`representative`): a connected patch
// of the surface around it. Collapses that would change the topology (the link condition),
// turn a face by more than 60°, leave a sliver or touch a boundary vertex are refused, and a
// vertex with three neighbours is not moved. On fine meshes the queue can run dry well above
// the target (such vertices pile up where collapses were refused); with `persist` every edge
// is then queued again with those vertices allowed to move, pass after pass while a pass
// collapses anything (the result is the same where the first pass reaches the target). The
// matcher uses it to run its distance computations at the resolution its samples need.
// Non-manifold meshes come back unchanged, unless `lockNonManifold`: then the vertices on
// non-manifold edges and those whose faces make several fans are kept with every edge at them.
//
//   topomatch::Decimation d = topomatch::decimate(mesh, 10000);
//   int c = d.representative[v];          // coarse vertex standing for input vertex v
//   int w = d.original[c];                // that vertex's index in the input
//   auto copies = topomatch::decimate(mesh, {4000, 1000}); // both sizes in one run
#pragma once

#include "topomatch/mesh.h"

#include <string>
#include <vector>

namespace topomatch {

struct Decimation {
    Mesh mesh;                       ///< the coarse mesh
    std::vector<int> original;       ///< coarse vertex → input vertex
    std::vector<int> representative; ///< input vertex → coarse vertex
    bool decimated = false;          ///< false: the input came back as it was
    /// Why fewer vertices could not be had, when the result has more than asked for (empty
    /// when the target was reached, or the mesh was no larger than it).
    std::string short_of_target;
};

Decimation decimate(const Mesh& mesh, std::size_t targetVertices, bool lockNonManifold = false, bool persist = false);

/// decimate() to several sizes in one run (any order; the results in the order asked): nothing
/// in a collapse depends on the size asked for, so each copy is the one decimate() gives for its
/// size alone, for about the cost of the smallest.
std::vector<Decimation> decimate(const Mesh& mesh, const std::vector<std::size_t>& targetVertices,
                                 bool lockNonManifold = false, bool persist = false);

} // namespace topomatch
