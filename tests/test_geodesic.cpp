// Geodesic distances against great circles on a sphere; pruned updates; flat plane exactness.
#include "topomatch/geodesic.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

using namespace topomatch;

namespace {
struct Error {
    double mean = 0.0, max = 0.0;
};
/// Relative error against R·acos(p·q) for the vertices at least 0.2 R from the source.
Error greatCircleError(const Mesh& m, const std::vector<double>& d, int source) {
    Error e;
    int n = 0;
    const Eigen::Vector3d s = m.vertices[source].normalized();
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
        const double exact = std::acos(std::clamp(s.dot(m.vertices[i].normalized()), -1.0, 1.0));
        if (exact < 0.2) continue;
        const double rel = std::abs(d[i] - exact) / exact;
        e.mean += rel, e.max = std::max(e.max, rel), ++n;
    }
    e.mean /= n;
    return e;
}
} // namespace

TEST_CASE("fast marching is within 1% of great circles on a sphere but edge Dijkstra is not") {
    const Mesh m = makeSphere(1.0, 5); // 10242 vertices
    const GeodesicSolver fmm(m), dijkstra(m, GeodesicSolver::Method::EdgeDijkstra);
    const Error ef = greatCircleError(m, fmm.distances({0}), 0);
    const Error ed = greatCircleError(m, dijkstra.distances({0}), 0);
    MESSAGE("fast marching: mean " << ef.mean << " max " << ef.max << "; edge Dijkstra: mean " << ed.mean
                                   << " max " << ed.max);
    CHECK(ef.mean < 0.01);
    CHECK(ef.max < 0.03);
    CHECK(ed.mean > 2.0 * ef.mean);
}

TEST_CASE("fast marching is exact on a flat grid from a vertex") {
    // Regular right-triangle grid: distances from a corner follow straight lines.
    Mesh m;
    const int n = 30;
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) m.vertices.emplace_back(i, j, 0.0);
    auto id = [&](int i, int j) { return i * (n + 1) + j; };
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            m.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
            m.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
        }
    const std::vector<double> d = GeodesicSolver(m).distances({id(0, 0)});
    // Exact up to the solver's single-precision copy of the triangles (a relative 6e-8 per
    // side length): the error per unit of distance stays at that level.
    double worst = 0.0;
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j)
            if (i + j > 0) worst = std::max(worst, std::abs(d[id(i, j)] - std::hypot(i, j)) / std::hypot(i, j));
    CHECK(d[id(0, 0)] == 0.0);
    CHECK(worst < 1e-7);
}

TEST_CASE("pruned updates equal the distances from the whole source set") {
    const Mesh m = makeSphere(1.0, 4);
    const GeodesicSolver g(m);
    std::vector<double> d = g.distances({5});
    g.update(d, 300);
    g.update(d, 1200);
    // Reference: the minimum of the three single-source distance fields.
    const std::vector<double> a = g.distances({5}), b = g.distances({300}), c = g.distances({1200});
    double worst = 0.0;
    for (std::size_t i = 0; i < d.size(); ++i) worst = std::max(worst, std::abs(d[i] - std::min({a[i], b[i], c[i]})));
    CHECK(worst < 1e-5); // measured 6.5e-7 (without the band past the boundary: 1.0e-2)
    CHECK(d[300] == 0.0);
    CHECK_THROWS(g.distances({-1}));
}
