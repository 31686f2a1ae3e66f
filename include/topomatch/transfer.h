// topomatch/transfer.h — carrying a sparse map to whole meshes (design §5).
//
// closestVertices() carries vertices of one surface (a level surface's samples) to the nearest
// vertices of another (the input mesh). denseMap() extends a map between matched anchors to
// every source vertex: each source vertex v is described by its distances to the anchors
// nearest it, and is sent to the target vertex w whose distances to those anchors' images
// agree best (least Σ |d_S(v, a) − d_T(w, a')|, an L1 fit that one wrong anchor cannot drag
// far). Only target vertices near the image of v's nearest anchor are candidates, so the
// cost is linear in the mesh sizes. Distances may be geodesic or biharmonic; both sides must
// be normalised alike (e.g. by each surface's diameter). Open meshes and meshes with
// topological noise need nothing special: only distances are used.
//
//   // rows k of S and T: distances from anchor k and from its image, to all vertices
//   std::vector<int> map = topomatch::denseMap(S, T);   // map[v] = target vertex
#pragma once

#include "topomatch/geodesic.h"
#include "topomatch/defaults.h"
#include "topomatch/mesh.h"

#include <vector>

namespace topomatch {

struct DenseMapOptions {
    int anchors = defaults::dense_anchors; ///< nearest anchors each vertex is fitted to
    double margin = 1.0;    ///< candidate radius beyond the nearest anchor, in target sampling radii
};

/// For every source vertex (a column of `source`), the target vertex (a column of `target`)
/// that fits it best. Row k of both: distances from anchor k on each surface, normalised
/// alike; infinite entries (unreached) never fit, and a source vertex no anchor reaches gets
/// −1. Deterministic; ties go to the lower vertex.
std::vector<int> denseMap(const DistanceRows& source, const DistanceRows& target,
                          const DenseMapOptions& options = {});

/// The same fit with the candidates given: source vertex v chooses among the target vertices
/// candidates[group[v]] (group −1: v keeps −1), each fitted to v's own nearest anchors. This
/// refines a coarser map, whose neighbourhood of each image gives the candidates. Distances
/// from the anchors only as far as the fit looks (NearDistances): anchors that do not reach a
/// vertex are infinitely far, as unreached entries of a DistanceRows.
std::vector<int> denseMapAmong(const NearDistances& source, const NearDistances& target, const std::vector<int>& group,
                               const std::vector<std::vector<int>>& candidates, const DenseMapOptions& options = {});

/// A dense map between two meshes from matched anchor vertices (source_anchors[k] ↔
/// target_anchors[k]), as the full method needs after carrying level-surface samples to the
/// input meshes: geodesic distances from the anchors on each mesh (normalised by the square
/// root of its area, which topological noise hardly changes), the L1 fit of denseMap(), then
/// `refinements` more fits from the target anchors moved to where the last fit sends the
/// source anchors (the two anchor sets were placed independently and are offset by up to a
/// sampling radius). Source vertices no anchor reaches (other components) take the image of
/// the nearest reached vertex.
struct AnchoredMap {
    std::vector<int> dense;          ///< dense[v]: target vertex of source vertex v
    std::vector<int> anchor_images;  ///< target vertex of each source anchor after the last fit
};
AnchoredMap denseMapFromAnchors(const Mesh& source, const Mesh& target, const std::vector<int>& source_anchors,
                                const std::vector<int>& target_anchors, const DenseMapOptions& options = {},
                                int refinements = 1);

/// The vertex of `to` nearest (Euclidean) to each of `vertices` of `from`.
std::vector<int> closestVertices(const Mesh& from, const std::vector<int>& vertices, const Mesh& to);

} // namespace topomatch
