// Biharmonic distances: the sphere's spectrum, symmetry, and a dense reference computation.
#include "topomatch/biharmonic.h"
#include "topomatch/shapes.h"

#include <doctest/doctest.h>

#include <Eigen/Eigenvalues>

#include <random>

using namespace topomatch;

TEST_CASE("the cotangent Laplacian of a unit sphere has eigenvalue 2, three times") {
    const Mesh m = makeSphere(1.0, 4);
    const BiharmonicDistance b(m, 8);
    REQUIRE(b.eigenvalues().size() == 8);
    for (int k = 0; k < 3; ++k) CHECK(b.eigenvalues()(k) == doctest::Approx(2.0).epsilon(0.01));
    for (int k = 3; k < 8; ++k) CHECK(b.eigenvalues()(k) == doctest::Approx(6.0).epsilon(0.02)); // l = 2
    const Eigen::SparseMatrix<double> L = cotanLaplacian(m);
    CHECK((L * Eigen::VectorXd::Ones(L.rows())).norm() < 1e-9); // rows sum to zero
    CHECK(lumpedMass(m).sum() == doctest::Approx(4.0 * M_PI).epsilon(0.01));
}

TEST_CASE("the unit sphere's first eigenvalues: l(l + 1) with multiplicity 2l + 1") {
    const LaplaceEigenpairs e = laplaceEigenpairs(makeSphere(1.0, 4), 15); // l = 1, 2, 3 (the constant dropped)
    REQUIRE(e.values.size() == 15);
    int k = 0;
    for (int l = 1; l <= 3; ++l)
        for (int m = 0; m < 2 * l + 1; ++m, ++k) {
            CAPTURE(k);
            CHECK(e.values(k) == doctest::Approx(l * (l + 1.0)).epsilon(0.02));
        }
    // The mass matrix makes them M-orthonormal.
    const Eigen::MatrixXd gram = e.vectors.transpose() * lumpedMass(makeSphere(1.0, 4)).asDiagonal() * e.vectors;
    CHECK((gram - Eigen::MatrixXd::Identity(15, 15)).norm() < 1e-6);
}

TEST_CASE("biharmonic distances equal a dense eigen-decomposition on a small irregular mesh") {
    Mesh m = makeSphere(1.0, 1); // 42 vertices
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-0.08, 0.08);
    for (auto& p : m.vertices) p += Eigen::Vector3d(u(rng), u(rng), u(rng)); // distinct eigenvalues
    const int K = 10;
    const BiharmonicDistance b(m, K);
    // Reference: L φ = λ M φ densely, the K smallest non-zero pairs.
    const Eigen::MatrixXd L = Eigen::MatrixXd(cotanLaplacian(m));
    const Eigen::MatrixXd M = lumpedMass(m).asDiagonal();
    const Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(L, M);
    const auto dist = [&](int x, int y) {
        double s = 0.0;
        for (int k = 1; k <= K; ++k) {
            const double d = eig.eigenvectors()(x, k) - eig.eigenvectors()(y, k);
            s += d * d / (eig.eigenvalues()(k) * eig.eigenvalues()(k));
        }
        return std::sqrt(s);
    };
    const SampleDistances s = b.sampleDistances({0, 5, 17, 30});
    const std::vector<int> ids = {0, 5, 17, 30};
    for (int i = 0; i < 4; ++i) {
        CHECK(s.between(i, i) == 0.0);
        for (int j = 0; j < 4; ++j) {
            CHECK(s.between(i, j) == s.between(j, i));
            CHECK(s.between(i, j) == doctest::Approx(dist(ids[std::size_t(i)], ids[std::size_t(j)])).epsilon(1e-6));
        }
        for (int v = 0; v < 42; ++v) CHECK(s.rows(i, v) == doctest::Approx(dist(ids[std::size_t(i)], v)).epsilon(1e-4));
    }
}
