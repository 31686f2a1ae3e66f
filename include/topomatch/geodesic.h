// topomatch/geodesic.h — geodesic distances on triangle meshes (for the matcher, design §4).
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

#include <Eigen/Core>

#include <limits>
#include <vector>

namespace topomatch {

/// Distances from a few sources (rows) to every vertex (columns).
using DistanceRows = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct SampleDistances {
    Eigen::MatrixXd between; ///< between(k, l): sample k to sample l (symmetric, zero diagonal)
    DistanceRows rows;       ///< rows(k, v): sample k to vertex v
};

/// Distances from several sources, each only within a radius, stored by vertex (compressed
/// rows): vertex v's entries are [start[v], start[v + 1]) of `source` (the index k into the
/// sources given, increasing) and `distance`. Local queries on large meshes reach a small part
/// of the surface: this holds what they reach, where a DistanceRows holds every vertex.
struct NearDistances {
    std::size_t sources = 0;
    std::vector<int> start;       ///< vertices + 1 offsets
    std::vector<int> source;
    std::vector<float> distance;
    std::size_t vertexCount() const { return start.empty() ? 0 : start.size() - 1; }
};

class GeodesicSolver {
public:
    enum class Method { FastMarching, EdgeDijkstra };

    explicit GeodesicSolver(const Mesh& mesh, Method method = Method::FastMarching);

    /// Distances from the nearest of `sources` to every vertex (infinity where unreachable,
    /// and beyond `radius`: the march stops there, so a small radius is a cheap local query).
    std::vector<double> distances(const std::vector<int>& sources,
                                  double radius = std::numeric_limits<double>::infinity()) const;

    /// d = min(d, distance from `source`), visiting only vertices the new source is closer to.
    void update(std::vector<double>& d, int source) const;

    /// Distance from `from` to the nearest vertex of `to` (infinity if none is reachable); the
    /// march stops when it reaches one, so it costs what the distance covers.
    double distance(int from, const std::vector<int>& to) const;

    /// Row k: distances from sources[k] to every vertex, as floats; rows in parallel, each
    /// the same as distances({sources[k]}, radius) would give.
    DistanceRows distanceRows(const std::vector<int>& sources,
                              double radius = std::numeric_limits<double>::infinity()) const;

    /// The entries of distanceRows(sources, radius) that are finite, stored by vertex; the
    /// same numbers.
    NearDistances nearDistances(const std::vector<int>& sources, double radius) const;

    /// What the matcher needs (design §4): each sample's distances to all vertices, and the
    /// symmetric matrix between the samples (entry (k, l), k < l, from row k).
    SampleDistances sampleDistances(const std::vector<int>& samples) const;

    std::size_t vertexCount() const { return internal_.size(); }

private:
    enum class Visit { Expand, Skip, Stop };
    struct Scratch;
    static Scratch& localScratch();
    template <class Accept>
    void march(Scratch& s, const std::vector<int>& sources, Accept&& accept) const;

    int checked(int vertex) const; // throws std::out_of_range

    Method method_;
    double slack_ = 0.0;               // pruning band: two mean edge lengths
    std::vector<int> original_, internal_; // vertices are renumbered breadth-first inside
    std::vector<int> start_;           // corners_ of internal vertex i: [start_[i], start_[i+1])
    struct Corner {            // triangle (v, w, u) seen from v: w is updated, u the other
        int w, u;
        float vw, vu;          // side lengths (uw is not needed: u's own march offers du + uw)
        float wx, wy;          // w in the plane with v at the origin and u on the +x axis
    };                         // 24 bytes: a march mostly waits on loading these
    static double unfold(const Corner& c, double dv, double du);
    std::vector<Corner> corners_;
};

} // namespace topomatch
