// topomatch/sampling.h — evenly spaced samples by geodesic farthest-point sampling (design §4).
//
// farthestPointSamples() picks N vertices: the first is the vertex geodesically farthest from
// a start vertex (for a Mesh: the vertex farthest from the centroid, so that the samples do
// not depend on the vertex order or on a rigid motion of the mesh), then each next one is
// the vertex farthest from those chosen (ties to the lowest index), with fast-marching
// distances updated only where the new sample is closer. The sampling radius r is the
// largest distance of any vertex to its nearest sample once the N are placed: every vertex
// lies within r of a sample and the samples are at least r apart (geodesically). defaultSampleCount() follows the paper:
// 80 samples for meshes up to 12.5K vertices, 280 from 20K, linear in between.
//
//   topomatch::Samples s = topomatch::farthestPointSamples(mesh, 80);
//   // s.vertices: 80 vertex ids, s.radius: the spacing reached
#pragma once

#include "topomatch/geodesic.h"

#include <vector>

namespace topomatch {

struct Samples {
    std::vector<int> vertices;
    double radius = 0.0;           ///< geodesic spacing reached (see above)
    std::vector<double> distance;  ///< distance of every vertex to its nearest sample
};

/// The paper's sample count for a mesh of `vertices` vertices.
int defaultSampleCount(std::size_t vertices);

/// N samples (fewer if the mesh has fewer reachable vertices).
Samples farthestPointSamples(const Mesh& mesh, int count);
Samples farthestPointSamples(const GeodesicSolver& solver, std::size_t vertexCount, int count, int start = 0);

/// The vertex farthest (Euclidean) from the vertex centroid, lowest index on ties; −1 if none.
int extremeVertex(const Mesh& mesh);

} // namespace topomatch
