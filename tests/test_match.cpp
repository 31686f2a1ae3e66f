// The EM matcher: MDS, D_iso, and a shape matched onto a permuted, rigidly moved copy.
#include "topomatch/geodesic.h"
#include "topomatch/match.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <numeric>
#include <random>

using namespace topomatch;

TEST_CASE("classical MDS recovers a planar point set up to rigid motion") {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const int n = 40;
    Eigen::MatrixXd P(n, 2);
    for (int i = 0; i < n; ++i) P(i, 0) = 3.0 * u(rng), P(i, 1) = u(rng);
    Eigen::MatrixXd D(n, n);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) D(i, j) = (P.row(i) - P.row(j)).norm();
    const Eigen::MatrixXd X = classicalMDS(D, 6);
    // The distances are reproduced, and the axes past the plane's two are empty.
    double worst = 0.0;
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) worst = std::max(worst, std::abs((X.row(i) - X.row(j)).norm() - D(i, j)));
    CHECK(worst < 1e-9);
    CHECK(X.rightCols(4).norm() < 1e-6);
    // The first axis is the long one (extent 3 against 1).
    CHECK(X.col(0).squaredNorm() > 4.0 * X.col(1).squaredNorm());
    // Procrustes: an orthogonal map and a translation carry the centred input onto X.
    const Eigen::MatrixXd A = P.rowwise() - P.colwise().mean(), B = X.leftCols(2);
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A.transpose() * B, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Matrix2d R = svd.matrixU() * svd.matrixV().transpose();
    CHECK((A * R - B).norm() < 1e-9);
}

TEST_CASE("D_iso is zero for an isometry and counts each mismatched pair") {
    Eigen::MatrixXd g(3, 3);
    g << 0, 0.2, 0.5, 0.2, 0, 0.4, 0.5, 0.4, 0;
    CHECK(isometricDistortion(g, g, {0, 1, 2}) == 0.0);
    // Swapping 0 and 1: pairs (0,2) and (1,2) become |0.5 − 0.4| and |0.4 − 0.5|, (0,1) stays.
    CHECK(isometricDistortion(g, g, {1, 0, 2}) == doctest::Approx((0.1 + 0.1) * 2 / 6.0));
}

namespace {
/// An asymmetric figure: a body with limbs of different lengths and directions.
Mesh figure() {
    return makeCapsuleUnion({{{0, 0, 0}, {0, 0, 1.2}, 0.25},
                             {{0, 0, 1.0}, {0.9, 0.1, 1.3}, 0.12},
                             {{0, 0, 1.0}, {-0.5, 0.3, 0.6}, 0.12},
                             {{0, 0, 0}, {0.3, -0.2, -0.9}, 0.14},
                             {{0, 0, 1.2}, {0, 0.15, 1.55}, 0.18}},
                            0.05);
}
} // namespace

TEST_CASE("a shape matches a permuted, rigidly moved copy of itself exactly") {
    const Mesh a = figure();
    REQUIRE(a.vertices.size() > 2000);
    // The copy: vertices shuffled, then rotated and shifted.
    std::vector<int> perm(a.vertices.size());
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), std::mt19937(3)); // a's vertex v is b's perm[v]
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    Mesh b;
    b.vertices.resize(a.vertices.size());
    for (std::size_t v = 0; v < a.vertices.size(); ++v)
        b.vertices[std::size_t(perm[v])] = R * a.vertices[v] + Eigen::Vector3d(5, -2, 1);
    for (const auto& t : a.faces) b.faces.push_back({perm[std::size_t(t[0])], perm[std::size_t(t[1])], perm[std::size_t(t[2])]});

    MatchOptions o;
    o.samples = 60;
    const Match m = matchMeshes(a, b, o);
    REQUIRE(m.dense.size() == a.vertices.size());
    CHECK(m.d_iso < 1e-6);
    CHECK(m.orientation > 0.9);
    std::size_t samplesRight = 0;
    for (std::size_t k = 0; k < m.source_samples.size(); ++k)
        samplesRight += m.target_samples[std::size_t(m.sample_map[k])] == perm[std::size_t(m.source_samples[k])];
    CHECK(samplesRight == m.source_samples.size());
    std::size_t right = 0;
    for (std::size_t v = 0; v < a.vertices.size(); ++v) right += m.dense[v] == perm[v];
    MESSAGE("dense map: " << right << " of " << a.vertices.size() << " vertices exact");
    CHECK(double(right) >= 0.99 * double(a.vertices.size()));
    // Where not exact, off by about an edge at most.
    const GeodesicSolver g(b);
    double worst = 0.0;
    for (std::size_t v = 0; v < a.vertices.size(); ++v)
        if (m.dense[v] != perm[v]) worst = std::max(worst, g.distance(m.dense[v], {perm[v]}));
    CHECK(worst < 0.1);
    // Deterministic.
    CHECK(matchMeshes(a, b, o).dense == m.dense);
}

TEST_CASE("the matcher rejects meshes it cannot sample") {
    Mesh tiny;
    tiny.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    tiny.faces = {{0, 1, 2}};
    CHECK_THROWS_AS(matchMeshes(tiny, makeSphere(1.0, 2)), std::invalid_argument);
}

TEST_CASE("several components: the largest are matched, the rest follow their nearest matched vertex") {
    const Mesh body = figure();
    // body plus a small ball beside it: two components; the other side stays in one piece.
    Mesh two = body;
    const Mesh ball = makeSphere(0.1, 2);
    const int base = int(two.vertices.size());
    for (const auto& p : ball.vertices) two.vertices.push_back(p + Eigen::Vector3d(0.8, 0, 1.0));
    for (const auto& t : ball.faces) two.faces.push_back({t[0] + base, t[1] + base, t[2] + base});
    MatchOptions o;
    o.samples = 60;
    const Match whole = matchMeshes(body, body, o);
    for (bool twoFirst : {true, false}) {
        CAPTURE(twoFirst);
        // Before, a whole mesh beside a split one was refused as "too few vertices".
        const Match m = twoFirst ? matchMeshes(two, body, o) : matchMeshes(body, two, o);
        CHECK(m.d_iso == doctest::Approx(whole.d_iso));
        REQUIRE(m.dense.size() == (twoFirst ? two : body).vertices.size());
        std::size_t exact = 0;
        for (int v = 0; v < base; ++v) exact += m.dense[std::size_t(v)] == whole.dense[std::size_t(v)];
        CHECK(exact == std::size_t(base)); // the ball changes nothing on the body
        for (int t : m.target_samples) CHECK(t < base);
        if (twoFirst) // each of the ball's vertices takes the image of the body's vertex nearest to it
            for (std::size_t v = std::size_t(base); v < two.vertices.size(); ++v) {
                std::size_t nearest = 0;
                for (std::size_t u = 1; u < std::size_t(base); ++u)
                    if ((two.vertices[u] - two.vertices[v]).squaredNorm() < (two.vertices[nearest] - two.vertices[v]).squaredNorm())
                        nearest = u;
                CHECK(m.dense[v] == m.dense[nearest]);
            }
    }
}

TEST_CASE("a non-manifold mesh is matched whole up to whole_non_manifold vertices, decimated around its non-manifold edge above") {
    const Mesh a = figure();
    // The copy with a fin: a third face on one edge.
    Mesh b = a;
    const auto t = b.faces[0];
    b.vertices.push_back((a.vertices[std::size_t(t[0])] + a.vertices[std::size_t(t[1])] + a.vertices[std::size_t(t[2])]) / 3.0);
    b.faces.push_back({t[0], t[1], int(b.vertices.size()) - 1});
    REQUIRE(analyzeTopology(b).nonmanifold_edges == 1);
    MatchOptions o;
    o.samples = 20; // coarse copies of 40 · 20 = 800 vertices
    REQUIRE(a.vertices.size() > 2000);
    const Match whole = matchMeshes(a, b, o);
    CHECK(whole.coarse_source_vertices == 800);
    CHECK(whole.coarse_target_vertices == b.vertices.size());
    o.whole_non_manifold = 1000;
    const Match m = matchMeshes(a, b, o);
    CHECK(m.coarse_source_vertices == 800);
    CHECK(m.coarse_target_vertices == 800);
    // The map takes nearly every vertex to itself (or within a few edges), fin or not.
    const GeodesicSolver g(b);
    REQUIRE(m.dense.size() == a.vertices.size());
    std::size_t near = 0;
    for (std::size_t v = 0; v < a.vertices.size(); ++v) near += g.distance(m.dense[v], {int(v)}) < 0.05;
    MESSAGE(near << " of " << a.vertices.size() << " vertices within 0.05 of themselves");
    CHECK(double(near) >= 0.95 * double(a.vertices.size()));
}
