// topomatch/collection.h — maps that agree over a collection of shapes (`batch --consistent`).
//
// A collection is the set of shapes that a list of pairs names. Matched pair by pair, each map
// inherits its own pair's worst global choice; a collection holds easy pairs through which a
// hard one can be reached. runBatch() with BatchOptions::consistent (batch.h) is made of the
// pieces here:
//  1. shapeGraph(): each shape joined to its `neighbours` nearest by shapeDescriptor() (the
//     distribution of distances between points spread over the surface, at unit area: shapes in
//     like poses lie near), and the minimum spanning tree's edges, so that every shape is
//     reached. Each edge is matched both ways by the method (method.h).
//  2. hubShape(): the shape whose matches fit best (the least median of its edges' fits, the
//     refinement's energy: a length at unit area). Topological noise raises the fit of every
//     match it is in, so the hub is the collection's cleanest shape as far as the fits tell.
//     The two best by the first round's edges are each matched to and from every shape, and
//     the one whose matches then fit best is the hub: every map goes through it.
//  3. Each asked pair composed through the hub (source → hub → target, composeMaps()) and
//     refined from anchors spread over the source (refine.h). Each leg is the map matched that
//     way or the reverse pair's inverted (invertMap()), so up to four compositions are the
//     refinement's starts and its fit chooses among them. Where the pair is
//     itself an edge, its direct map and the composed one compete by the refinement's fit, as
//     the refinement's starts do. (A pair whose maps to or from the hub failed goes along the
//     graph's most reliable path instead, reliablePath().)
// cycleError() measures how far each map and its reverse's disagree (the summary's cycle error).
//
//   auto d = topomatch::shapeDescriptor(mesh);            // one per shape
//   auto edges = topomatch::shapeGraph({d0, d1, d2, d3}, 2); // (i, j), i < j
//   double e = topomatch::cycleError(a, topomatch::composeMaps(ab, ba)); // 0: the cycle closes
#pragma once

#include "topomatch/mesh.h"

#include <cstddef>
#include <map>
#include <utility>
#include <vector>

namespace topomatch {

/// The distances between 1024 points spread over the surface by area (a fixed pseudo-random
/// sequence: the same mesh gives the same descriptor), scaled to unit area, at 128 quantiles.
/// Invariant to rigid motions and scale; throws InputError for a mesh without area.
std::vector<double> shapeDescriptor(const Mesh& mesh);

/// The 1-D earth mover's distance between two descriptors' distributions (the mean absolute
/// difference of their quantiles).
double descriptorDistance(const std::vector<double>& a, const std::vector<double>& b);

/// The collection's graph: each shape with its `neighbours` nearest (ties to the lower index)
/// and the minimum spanning tree of the descriptor distances; edges (i, j) with i < j, sorted.
std::vector<std::pair<std::size_t, std::size_t>> shapeGraph(const std::vector<std::vector<double>>& descriptors,
                                                            int neighbours);

/// a → c from a → b and b → c (vertex maps: map[v] is v's image).
std::vector<int> composeMaps(const std::vector<int>& ab, const std::vector<int>& bc);

/// b → a from a map a → b (vertex indices; `target` is b): each vertex of b takes the vertex of a
/// whose image lies nearest to it on b (ties: the lowest index). A map and the reverse pair's map
/// inverted are two estimates of one correspondence.
std::vector<int> invertMap(const Mesh& target, const std::vector<int>& ab);

/// How far a map of `mesh` to itself (a cycle of maps) moves its vertices: the mean distance of
/// a vertex from its image, over the square root of the mesh's area (0: the cycle closes).
double cycleError(const Mesh& mesh, const std::vector<int>& around);

/// The shapes by the median fit of the directed edges each is in (`fit`: edge (i, j) → its fit),
/// least first (ties to the lower index); shapes in no edge last. With `among`, only those.
std::vector<std::size_t> hubOrder(std::size_t shapes, const std::map<std::pair<std::size_t, std::size_t>, double>& fit,
                                  const std::vector<std::size_t>& among = {});
/// hubOrder()'s first.
std::size_t hubShape(std::size_t shapes, const std::map<std::pair<std::size_t, std::size_t>, double>& fit,
                     const std::vector<std::size_t>& among = {});

/// The most reliable path from `from` to `to` over directed edges of non-negative cost, without
/// the edge (from, to) itself: of the paths whose largest cost is least (a path is as reliable
/// as its worst map), the one of least summed cost (ties: found first by vertex order); empty
/// when there is none.
std::vector<std::size_t> reliablePath(std::size_t shapes, const std::map<std::pair<std::size_t, std::size_t>, double>& cost,
                                      std::size_t from, std::size_t to);

} // namespace topomatch
