// Minimum-cost assignment against brute force, rectangular cases, ties and bad input.
#include "topomatch/assignment.h"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

using namespace topomatch;

namespace {
/// The best total over all injective row → column maps, by enumeration.
double bruteForce(const Eigen::MatrixXd& c) {
    const int n = int(c.rows()), m = int(c.cols());
    std::vector<int> cols(m);
    std::iota(cols.begin(), cols.end(), 0);
    double best = std::numeric_limits<double>::infinity();
    // Every permutation of the columns; the first n give an injective map.
    do {
        double s = 0.0;
        for (int i = 0; i < n; ++i) s += c(i, cols[i]);
        best = std::min(best, s);
    } while (std::next_permutation(cols.begin(), cols.end()));
    return best;
}

bool injective(const Assignment& a, int m) {
    std::vector<int> seen(m, 0);
    for (int j : a.column) {
        if (j < 0 || j >= m || seen[j]) return false;
        seen[j] = 1;
    }
    return true;
}
} // namespace

TEST_CASE("assignment equals brute force on random square and rectangular matrices") {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> uni(-5.0, 5.0);
    std::uniform_int_distribution<int> small(0, 3);
    int checked = 0;
    for (int trial = 0; trial < 300; ++trial) {
        const int n = 1 + trial % 7, m = n + (trial / 7) % 2; // up to 7×8
        Eigen::MatrixXd c(n, m);
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < m; ++j) c(i, j) = trial % 3 == 0 ? double(small(rng)) : uni(rng); // ties too
        const Assignment a = solveAssignment(c);
        REQUIRE(injective(a, m));
        double s = 0.0;
        for (int i = 0; i < n; ++i) s += c(i, a.column[i]);
        CHECK(a.cost == doctest::Approx(s));
        CHECK(a.cost == doctest::Approx(bruteForce(c)).epsilon(1e-12));
        ++checked;
    }
    CHECK(checked == 300);
}

TEST_CASE("assignment recovers a hidden permutation and is deterministic") {
    const int n = 280;
    std::mt19937 rng(3);
    std::vector<int> perm(n);
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    std::uniform_real_distribution<double> uni(1.0, 2.0);
    Eigen::MatrixXd c(n, n);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) c(i, j) = j == perm[i] ? 0.0 : uni(rng);
    const Assignment a = solveAssignment(c);
    CHECK(a.column == perm);
    CHECK(a.cost == 0.0);
    CHECK(solveAssignment(c).column == a.column);
}

TEST_CASE("assignment rejects more rows than columns and non-finite costs") {
    CHECK_THROWS_AS(solveAssignment(Eigen::MatrixXd::Zero(3, 2)), std::invalid_argument);
    Eigen::MatrixXd c = Eigen::MatrixXd::Zero(2, 2);
    c(0, 1) = std::nan("");
    CHECK_THROWS_AS(solveAssignment(c), std::invalid_argument);
    CHECK(solveAssignment(Eigen::MatrixXd(0, 4)).column.empty());
}
