// Geodesic farthest-point sampling.
#include "topomatch/sampling.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace topomatch {

int defaultSampleCount(std::size_t n) {
    if (n <= 12500) return 80;
    if (n >= 20000) return 280;
    return int(std::lround(80.0 + 200.0 * double(n - 12500) / 7500.0));
}

namespace {
/// The farthest finite entry, lowest index on ties; -1 if none is positive.
int farthest(const std::vector<double>& d) {
    int best = -1;
    double bd = 0.0;
    for (int i = 0; i < int(d.size()); ++i)
        if (std::isfinite(d[i]) && d[i] > bd) bd = d[i], best = i;
    return best;
}
} // namespace

int extremeVertex(const Mesh& mesh) {
    if (mesh.vertices.empty()) return -1;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const auto& p : mesh.vertices) centroid += p;
    centroid /= double(mesh.vertices.size());
    int best = 0;
    double bd = -1.0;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
        const double d = (mesh.vertices[v] - centroid).squaredNorm();
        if (d > bd) bd = d, best = int(v);
    }
    return best;
}

Samples farthestPointSamples(const GeodesicSolver& g, std::size_t n, int count, int start) {
    if (count < 1) throw std::invalid_argument("farthestPointSamples: count must be positive");
    Samples s;
    if (n == 0) return s;
    if (start < 0 || std::size_t(start) >= n) start = 0;
    int first = farthest(g.distances({start}));
    if (first < 0) first = start;
    s.vertices.push_back(first);
    s.distance = g.distances({first});
    while (int(s.vertices.size()) < count) {
        const int next = farthest(s.distance);
        if (next < 0) break; // every reachable vertex is a sample
        s.radius = s.distance[next];
        s.vertices.push_back(next);
        g.update(s.distance, next);
    }
    if (int(s.vertices.size()) == count) {
        // The radius reached: the farthest a vertex now is from its nearest sample.
        const int far = farthest(s.distance);
        s.radius = far < 0 ? 0.0 : s.distance[far];
    }
    return s;
}

Samples farthestPointSamples(const Mesh& mesh, int count) {
    return farthestPointSamples(GeodesicSolver(mesh), mesh.vertices.size(), count, extremeVertex(mesh));
}

} // namespace topomatch
