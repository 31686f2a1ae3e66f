// Farthest-point sampling: covering and packing radius, determinism, the paper's counts.
#include "topomatch/sampling.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

using namespace topomatch;

TEST_CASE("farthest-point samples cover the sphere within r and lie at least r apart") {
    const Mesh m = makeSphere(1.0, 4);
    const GeodesicSolver g(m);
    const Samples s = farthestPointSamples(g, m.vertices.size(), 80, extremeVertex(m));
    REQUIRE(s.vertices.size() == 80);
    // Covering: every vertex within r of a sample (the returned field, and a fresh march).
    const std::vector<double> fresh = g.distances(s.vertices);
    CHECK(*std::max_element(s.distance.begin(), s.distance.end()) == doctest::Approx(s.radius));
    CHECK(*std::max_element(fresh.begin(), fresh.end()) <= s.radius * 1.01);
    // Packing: pairwise geodesic distances between samples at least the spacing of the last
    // pick (which is >= r).
    double minPair = 1e9;
    for (std::size_t a = 0; a < s.vertices.size(); ++a) {
        const std::vector<double> d = g.distances({s.vertices[a]});
        for (std::size_t b = a + 1; b < s.vertices.size(); ++b) minPair = std::min(minPair, d[s.vertices[b]]);
    }
    CHECK(minPair >= s.radius * 0.99);
    // Even spacing on a unit sphere: 80 caps of radius r cover the area 4π, so r is of the
    // order of sqrt(4/80) ≈ 0.22; FPS lands between that and twice it.
    CHECK(s.radius > 0.22);
    CHECK(s.radius < 0.45);
    // Deterministic, distinct.
    const Samples again = farthestPointSamples(m, 80);
    CHECK(again.vertices == s.vertices);
    auto sorted = s.vertices;
    std::sort(sorted.begin(), sorted.end());
    CHECK(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end());
}

TEST_CASE("sample counts follow the paper and small meshes are exhausted gracefully") {
    CHECK(defaultSampleCount(1500) == 80);
    CHECK(defaultSampleCount(12500) == 80);
    CHECK(defaultSampleCount(20000) == 280);
    CHECK(defaultSampleCount(50000) == 280);
    CHECK(defaultSampleCount(16250) == 180);
    const Mesh tiny = makeSphere(1.0, 0); // 12 vertices
    const Samples s = farthestPointSamples(tiny, 80);
    CHECK(s.vertices.size() == 12);
    CHECK_THROWS(farthestPointSamples(tiny, 0));
}
