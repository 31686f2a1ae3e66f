// topomatch/geodesic.h — geodesic distances on triangle meshes (for the matcher, DESIGN §4).
//
// GeodesicSolver computes distances from one or more source vertices to every vertex by fast
// marching: vertices are accepted in order of distance (a heap, as Dijkstra), and a vertex is
// updated through each triangle whose other two vertices are accepted by unfolding the
// triangle into the plane and placing the virtual point source those two distances imply
// (exact for distances from a point in a flat region; edge paths where the straight line
// would leave the triangle). Plain edge Dijkstra overestimates by several percent and depends
// on the triangulation; the error of both against great circles on a sphere is in
// BENCHMARKS.md. The solver keeps the mesh's adjacency, so many queries share the set-up;
// `update` lowers an existing distance array only where a new source is closer, which is what
// farthest-point sampling needs.
//
//   topomatch::GeodesicSolver g(mesh);
//   std::vector<double> d = g.distances({17});         // from vertex 17
//   g.update(d, 42);                                    // now min over {17, 42}
#pragma once

#include "topomatch/mesh.h"

#include <vector>

namespace topomatch {

class GeodesicSolver {
public:
    enum class Method { FastMarching, EdgeDijkstra };

    explicit GeodesicSolver(const Mesh& mesh, Method method = Method::FastMarching);

    /// Distances from the nearest of `sources` to every vertex (infinity where unreachable).
    std::vector<double> distances(const std::vector<int>& sources) const;

    /// d = min(d, distance from `source`), visiting only vertices the new source is closer to.
    void update(std::vector<double>& d, int source) const;

private:
    void march(std::vector<double>& d, const std::vector<int>& sources, bool prune) const;
    double triangleUpdate(int c, int a, int b, const std::vector<double>& d) const;

    Mesh mesh_;
    Method method_;
    double slack_ = 0.0; // pruning band: two mean edge lengths
    VertexFaces adjacency_;
};

} // namespace topomatch
