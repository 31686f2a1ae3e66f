// The EM isometric matcher: MDS initialisation, E-step/M-step iterations, orientation check.
#include "topomatch/match.h"

#include "topomatch/assignment.h"
#include "topomatch/biharmonic.h"
#include "topomatch/decimate.h"
#include "topomatch/errors.h"
#include "topomatch/geodesic.h"
#include "topomatch/sampling.h"
#include "topomatch/transfer.h"

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <functional>
#include <limits>
#include <memory>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <tuple>

namespace topomatch {

Eigen::MatrixXd classicalMDS(const Eigen::MatrixXd& distances, int dimensions) {
    const Eigen::Index n = distances.rows();
    if (distances.cols() != n) throw std::invalid_argument("classicalMDS: the distance matrix must be square");
    if (dimensions < 1) throw std::invalid_argument("classicalMDS: dimensions must be positive");
    Eigen::MatrixXd X = Eigen::MatrixXd::Zero(n, dimensions);
    if (n == 0) return X;
    // B = -1/2 J D² J with J = I - 11ᵀ/n.
    Eigen::MatrixXd B = distances.array().square().matrix();
    const Eigen::VectorXd rowMean = B.rowwise().mean();
    const double mean = rowMean.mean();
    B.colwise() -= rowMean;
    B.rowwise() -= rowMean.transpose();
    B.array() += mean;
    B *= -0.5;
    B = 0.5 * (B + B.transpose());
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(B);
    for (int k = 0; k < dimensions && k < n; ++k) {
        const Eigen::Index e = n - 1 - k; // eigenvalues ascend
        const double lambda = eig.eigenvalues()(e);
        if (lambda <= 0.0) break;
        Eigen::VectorXd v = eig.eigenvectors().col(e);
        // A fixed sign (largest entry positive) so the result does not depend on the solver's.
        Eigen::Index at = 0;
        v.cwiseAbs().maxCoeff(&at);
        if (v(at) < 0) v = -v;
        X.col(k) = v * std::sqrt(lambda);
    }
    return X;
}

double isometricDistortion(const Eigen::MatrixXd& gs, const Eigen::MatrixXd& gt, const std::vector<int>& map) {
    const Eigen::Index n = gs.rows();
    if (Eigen::Index(map.size()) != n || n < 2) return 0.0;
    double total = 0.0;
    for (Eigen::Index l = 0; l < n; ++l) {
        const int ml = map[std::size_t(l)];
        for (Eigen::Index i = 0; i < n; ++i)
            if (i != l) total += std::abs(gs(i, l) - gt(map[std::size_t(i)], ml));
    }
    return total / double(n * (n - 1));
}

namespace {

/// The `count` samples nearest to sample i under g, i itself left out (ties: lower index).
std::vector<int> nearestOf(const Eigen::MatrixXd& g, int i, int count) {
    const int n = int(g.rows());
    std::vector<int> order(static_cast<std::size_t>(n));
    std::iota(order.begin(), order.end(), 0);
    const int m = std::min(count + 1, n);
    std::partial_sort(order.begin(), order.begin() + m, order.end(), [&](int a, int b) {
        return g(i, a) < g(i, b) || (g(i, a) == g(i, b) && a < b);
    });
    std::vector<int> out;
    for (int k = 0; k < m; ++k)
        if (order[std::size_t(k)] != i) out.push_back(order[std::size_t(k)]);
    out.resize(std::min<std::size_t>(out.size(), std::size_t(count)));
    return out;
}

/// Local triangles of the source samples: each sample with pairs of its 3rd to 12th nearest
/// samples that span a proper angle at it (sin ≥ 0.6). The nearest ones are left out: the
/// two sample sets are offset by up to half a spacing, which turns small triangles at
/// random; with these, a correct map keeps about 80% and its mirror about 20% (FAUST_r).
struct Triangle {
    int i, j, k;
    bool positive;
};

double orientedArea(const SampleFrames& f, int i, int j, int k, double* sine) {
    const Eigen::Vector3d a = f.position[std::size_t(j)] - f.position[std::size_t(i)];
    const Eigen::Vector3d b = f.position[std::size_t(k)] - f.position[std::size_t(i)];
    const Eigen::Vector3d c = a.cross(b);
    const double len = a.norm() * b.norm();
    if (sine) *sine = len > 0.0 ? c.norm() / len : 0.0;
    return c.dot(f.normal[std::size_t(i)]);
}

std::vector<Triangle> localTriangles(const Eigen::MatrixXd& gs, const SampleFrames& fs) {
    std::vector<Triangle> out;
    const int n = int(gs.rows());
    if (int(fs.position.size()) != n || int(fs.normal.size()) != n || n < 3) return out;
    for (int i = 0; i < n; ++i) {
        // The 3rd to 12th nearest (fewer on tiny sets).
        const std::vector<int> near = nearestOf(gs, i, 12);
        const int m = int(near.size());
        for (int a = std::max(0, std::min(2, m - 2)); a < m; ++a)
            for (int b = a + 1; b < m; ++b) {
                const int j = near[std::size_t(a)], k = near[std::size_t(b)];
                double sine = 0.0;
                const double area = orientedArea(fs, i, j, k, &sine);
                if (sine >= 0.6) out.push_back({i, j, k, area > 0.0});
            }
    }
    return out;
}

double agreement(const std::vector<Triangle>& triangles, const SampleFrames& ft, const std::vector<int>& map) {
    if (triangles.empty() || ft.position.empty()) return 0.5;
    double kept = 0.0;
    for (const Triangle& t : triangles) {
        double sine = 0.0;
        const double area = orientedArea(ft, map[std::size_t(t.i)], map[std::size_t(t.j)], map[std::size_t(t.k)], &sine);
        if (sine < 0.05) kept += 0.5; // collapsed on the target: no vote
        else if ((area > 0.0) == t.positive) kept += 1.0;
    }
    return kept / double(triangles.size());
}

/// Orientation cost of s_i ↔ t_j against the current map: the fraction of s_i's local
/// triangles (s_i, s_a, s_b) whose images (t_j, t_map(a), t_map(b)) turn the other way about
/// t_j's normal. `first[i]` indexes s_i's triangles in `triangles` (grouped by i).
/// With A, B the images of s_a, s_b and p, n the position and normal of t_j, the turning sense
/// is the sign of ((A − p) × (B − p))·n = (A × B)·n + (B − A)·(p × n): a dot product of a
/// 6-vector of the triangle with a 6-vector of t_j, so each sample's triangles against every
/// t_j are one matrix product.
Eigen::MatrixXd orientationCosts(const std::vector<Triangle>& triangles, const std::vector<std::size_t>& first,
                                 const SampleFrames& ft, const std::vector<int>& map) {
    const Eigen::Index n = Eigen::Index(map.size());
    // Positions about the samples' centroid: the two terms are each of the size |A||B|, which
    // far from the origin would drown their difference.
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const auto& p : ft.position) centre += p;
    centre /= double(std::max<std::size_t>(1, ft.position.size()));
    const auto at = [&](int j) -> Eigen::Vector3d { return ft.position[std::size_t(j)] - centre; };
    Eigen::MatrixXd frame(6, n); // column j: n_j, then p_j × n_j
    for (Eigen::Index j = 0; j < n; ++j) {
        const Eigen::Vector3d& nj = ft.normal[std::size_t(j)];
        frame.col(j) << nj, at(int(j)).cross(nj);
    }
    Eigen::MatrixXd cost = Eigen::MatrixXd::Constant(n, n, 0.5);
    Eigen::MatrixXd own, side;
    for (Eigen::Index i = 0; i < n; ++i) {
        const std::size_t begin = first[std::size_t(i)], end = first[std::size_t(i) + 1];
        if (begin == end) continue;
        own.resize(Eigen::Index(end - begin), 6);
        for (std::size_t t = begin; t < end; ++t) {
            const Eigen::Vector3d A = at(map[std::size_t(triangles[t].j)]), B = at(map[std::size_t(triangles[t].k)]);
            // A positive source triangle is turned where the image's sense is negative: flip
            // the row of the positive ones, so "turned" is always side > 0.
            const double sign = triangles[t].positive ? -1.0 : 1.0;
            own.row(Eigen::Index(t - begin)) << sign * A.cross(B).transpose(), sign * (B - A).transpose();
        }
        side.noalias() = own * frame;
        // Where t_j is A or B itself the image triangle is degenerate: exactly no vote, as the
        // product form would leave rounding noise there.
        for (std::size_t t = begin; t < end; ++t) {
            side(Eigen::Index(t - begin), map[std::size_t(triangles[t].j)]) = 0.0;
            side(Eigen::Index(t - begin), map[std::size_t(triangles[t].k)]) = 0.0;
        }
        const double count = double(end - begin);
        for (Eigen::Index j = 0; j < n; ++j) {
            double turned = 0.0;
            for (Eigen::Index t = 0; t < side.rows(); ++t) {
                const double s = side(t, j);
                turned += s > 0.0 ? 1.0 : s == 0.0 ? 0.5 : 0.0;
            }
            cost(i, j) = turned / count;
        }
    }
    return cost;
}

/// E-step cost: d_iso(s_i, t_j) against the current map, for all i, j.
Eigen::MatrixXd distortionCosts(const Eigen::MatrixXd& gs, const Eigen::MatrixXd& gt, const std::vector<int>& map) {
    const Eigen::Index n = gs.rows();
    // Q(l, j) = gt(map l, j): column j holds target sample j's distances to the images.
    Eigen::MatrixXd Q(n, n);
    for (Eigen::Index l = 0; l < n; ++l) Q.row(l) = gt.row(map[std::size_t(l)]);
    Eigen::MatrixXd cost(n, n);
    // cost(i, j) = Σ_l |gs(l, i) − Q(l, j)| minus the term l = i, which is |0 − gt(map i, j)|.
    // Four rows at a time: each column of Q is read once per four rows (n = 280: Q is 627 KB
    // and was streamed once per row).
    constexpr Eigen::Index kRows = 4;
    for (Eigen::Index i0 = 0; i0 < n; i0 += kRows) {
        const Eigen::Index rows = std::min(kRows, n - i0);
        const double* g[kRows];
        for (Eigen::Index r = 0; r < kRows; ++r) g[r] = gs.col(i0 + std::min(r, rows - 1)).data();
        for (Eigen::Index j = 0; j < n; ++j) {
            const double* q = Q.col(j).data();
            double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
            for (Eigen::Index l = 0; l < n; ++l) {
                const double v = q[l];
                a0 += std::abs(g[0][l] - v);
                a1 += std::abs(g[1][l] - v);
                a2 += std::abs(g[2][l] - v);
                a3 += std::abs(g[3][l] - v);
            }
            const double sums[kRows] = {a0, a1, a2, a3};
            for (Eigen::Index r = 0; r < rows; ++r) cost(i0 + r, j) = sums[r] - Q(i0 + r, j);
        }
    }
    return cost / double(std::max<Eigen::Index>(1, n - 1));
}

/// Greedy M-step refinement: swap the images of two samples while that lowers D_iso. Only
/// samples whose images are near each other (`near`, on the target) are tried: after the
/// assignment, far swaps practically never pay, and this makes a sweep O(n²·|near|).
void greedySwaps(const Eigen::MatrixXd& gs, const Eigen::MatrixXd& gt, const std::vector<std::vector<int>>& near,
                 std::vector<int>& map, int sweeps) {
    const Eigen::Index n = gs.rows();
    std::vector<int> inverse(static_cast<std::size_t>(n), -1);
    for (Eigen::Index i = 0; i < n; ++i) inverse[std::size_t(map[std::size_t(i)])] = int(i);
    // P(i, l) = gt(map i, map l), kept in step with the swaps.
    Eigen::MatrixXd P(n, n);
    for (Eigen::Index i = 0; i < n; ++i)
        for (Eigen::Index l = 0; l < n; ++l) P(i, l) = gt(map[std::size_t(i)], map[std::size_t(l)]);
    for (int sweep = 0; sweep < sweeps; ++sweep) {
        bool changed = false;
        for (Eigen::Index a = 0; a < n; ++a)
            for (int t : near[std::size_t(map[std::size_t(a)])]) {
                const Eigen::Index b = inverse[std::size_t(t)];
                if (b < 0 || b == a) continue;
                // Change of Σ_l over the pairs (a, l) and (b, l), l ∉ {a, b} (P and gs are
                // symmetric, so columns stand for rows).
                double delta = (gs.col(a) - P.col(b)).cwiseAbs().sum() + (gs.col(b) - P.col(a)).cwiseAbs().sum() -
                               (gs.col(a) - P.col(a)).cwiseAbs().sum() - (gs.col(b) - P.col(b)).cwiseAbs().sum();
                // Remove the entries l = a and l = b of those four sums.
                delta -= std::abs(gs(a, a) - P(a, b)) + std::abs(gs(a, b) - P(b, b)) + std::abs(gs(b, a) - P(a, a)) +
                         std::abs(gs(b, b) - P(b, a));
                delta += std::abs(gs(a, a) - P(a, a)) + std::abs(gs(a, b) - P(b, a)) + std::abs(gs(b, a) - P(a, b)) +
                         std::abs(gs(b, b) - P(b, b));
                if (delta < -1e-12) {
                    std::swap(map[std::size_t(a)], map[std::size_t(b)]);
                    inverse[std::size_t(map[std::size_t(a)])] = int(a);
                    inverse[std::size_t(map[std::size_t(b)])] = int(b);
                    P.row(a).swap(P.row(b));
                    P.col(a).swap(P.col(b));
                    changed = true;
                }
            }
        if (!changed) break;
    }
}

struct Candidate {
    std::vector<int> map;
    double d_iso = 0.0, orientation = 0.5;
    int iterations = 0;
};

/// Starts for the EM from the MDS embeddings (k = 6): every sign pattern of the axes, and the
/// swaps of near-equal adjacent axes, scored by the D_iso of a nearest-neighbour map; the
/// best 32 are made one-to-one by assignment. `tried` receives the number of alignments.
std::vector<Candidate> alignmentStarts(const Eigen::MatrixXd& gs, const Eigen::MatrixXd& gt,
                                       const std::vector<Triangle>& triangles, const SampleFrames& ft, bool oriented,
                                       int& tried) {
    const Eigen::Index n = gs.rows();
    constexpr int kDims = 6;
    const Eigen::MatrixXd Xs = classicalMDS(gs, kDims), Xt = classicalMDS(gt, kDims);
    // Axis orders to try: as sorted, and with adjacent near-equal axes swapped (on either side).
    std::vector<std::array<int, kDims>> orders(1);
    std::iota(orders[0].begin(), orders[0].end(), 0);
    for (int k = 0; k + 1 < kDims && orders.size() < 4; ++k) {
        const auto ratio = [&](const Eigen::MatrixXd& X) {
            const double a = X.col(k).squaredNorm(), b = X.col(k + 1).squaredNorm();
            return a > 0.0 ? b / a : 0.0;
        };
        if (std::max(ratio(Xs), ratio(Xt)) < 0.8) continue;
        const std::size_t count = orders.size();
        for (std::size_t o = 0; o < count; ++o) {
            auto swapped = orders[o];
            std::swap(swapped[std::size_t(k)], swapped[std::size_t(k + 1)]);
            orders.push_back(swapped);
        }
    }
    // Every sign pattern and order: a quick nearest-neighbour map scores it; the best few
    // then get a one-to-one assignment.
    struct Quick {
        double score;
        int signs;
        std::size_t order;
    };
    std::vector<Quick> quick;
    // The target embedding with axes reordered and signs flipped (bit k: axis k).
    const auto aligned = [&](int signs, const std::array<int, kDims>& order) {
        Eigen::MatrixXd Y(n, kDims);
        for (int k = 0; k < kDims; ++k) Y.col(k) = ((signs >> k) & 1 ? -1.0 : 1.0) * Xt.col(order[std::size_t(k)]);
        return Y;
    };
    for (std::size_t o = 0; o < orders.size(); ++o)
        for (int signs = 0; signs < (1 << kDims); ++signs) {
            const Eigen::MatrixXd Y = aligned(signs, orders[o]);
            std::vector<int> nearest(static_cast<std::size_t>(n));
            for (Eigen::Index i = 0; i < n; ++i) {
                Eigen::Index j = 0;
                (Y.rowwise() - Xs.row(i)).rowwise().squaredNorm().minCoeff(&j);
                nearest[std::size_t(i)] = int(j);
            }
            quick.push_back({isometricDistortion(gs, gt, nearest), signs, o});
        }
    std::stable_sort(quick.begin(), quick.end(), [](const Quick& a, const Quick& b) { return a.score < b.score; });
    // 32 of them: with 8, FAUST_r 004->013 and 008->018 started only from alignments the EM
    // could not bring back (errors 0.71 and 0.30 against 0.052 and 0.092 with 32).
    const std::size_t keep = std::min<std::size_t>(quick.size(), 32);
    const auto embeddingCost = [&](const Eigen::MatrixXd& Y) {
        Eigen::MatrixXd cost(n, n);
        for (Eigen::Index i = 0; i < n; ++i) cost.row(i) = (Y.rowwise() - Xs.row(i)).rowwise().norm().transpose();
        return cost;
    };
    std::vector<Candidate> starts;
    for (std::size_t q = 0; q < keep; ++q) {
        Candidate c;
        c.map = solveAssignment(embeddingCost(aligned(quick[q].signs, orders[quick[q].order]))).column;
        c.d_iso = isometricDistortion(gs, gt, c.map);
        c.orientation = oriented ? agreement(triangles, ft, c.map) : 0.5;
        starts.push_back(std::move(c));
    }
    tried = int(quick.size());
    return starts;
}

} // namespace

double orientationAgreement(const Eigen::MatrixXd& gs, const SampleFrames& fs, const SampleFrames& ft,
                            const std::vector<int>& map) {
    return agreement(localTriangles(gs, fs), ft, map);
}

SampleMatch matchSamples(const Eigen::MatrixXd& gs, const Eigen::MatrixXd& gt, const SampleFrames& fs,
                         const SampleFrames& ft, const MatchOptions& options) {
    constexpr int kCoarseSamples = 80;
    const Eigen::Index n = gs.rows();
    if (gs.cols() != n || gt.rows() != n || gt.cols() != n)
        throw std::invalid_argument("matchSamples: the two sample sets must have equal size");
    if (!gs.allFinite() || !gt.allFinite())
        throw std::invalid_argument("matchSamples: infinite distances (is a mesh in several pieces?)");
    SampleMatch out;
    out.map.resize(std::size_t(n));
    std::iota(out.map.begin(), out.map.end(), 0);
    if (n < 2) return out;

    const std::vector<Triangle> triangles = options.orientation ? localTriangles(gs, fs) : std::vector<Triangle>{};
    const bool oriented = !triangles.empty() && !ft.position.empty();
    std::vector<Candidate> starts;
    if (n > kCoarseSamples * 3 / 2) {
        // Many samples: the alignments are searched on the first kCoarseSamples of each set
        // (a farthest-point sequence's prefix is itself an even sampling), and each distinct
        // coarse result starts the full EM: its assignment to the full sets by d_iso against
        // the coarse correspondences.
        const auto prefix = [](const SampleFrames& f) {
            SampleFrames p;
            if (f.position.size() >= std::size_t(kCoarseSamples)) {
                p.position.assign(f.position.begin(), f.position.begin() + kCoarseSamples);
                p.normal.assign(f.normal.begin(), f.normal.begin() + kCoarseSamples);
            }
            return p;
        };
        const SampleMatch coarse = matchSamples(gs.topLeftCorner(kCoarseSamples, kCoarseSamples),
                                                gt.topLeftCorner(kCoarseSamples, kCoarseSamples), prefix(fs), prefix(ft),
                                                options);
        out.candidates = coarse.candidates;
        for (const auto& a : coarse.alternatives) {
            if (starts.size() >= 8) break; // 4: 0.0486 -> 0.1254 over six pairs at 150 samples
            Eigen::MatrixXd cost(n, n);
            for (Eigen::Index i = 0; i < n; ++i)
                for (Eigen::Index j = 0; j < n; ++j) {
                    double sum = 0.0;
                    for (int k = 0; k < kCoarseSamples; ++k) sum += std::abs(gs(i, k) - gt(j, a.map[std::size_t(k)]));
                    cost(i, j) = sum;
                }
            Candidate c;
            c.map = solveAssignment(cost).column;
            c.d_iso = isometricDistortion(gs, gt, c.map);
            c.orientation = oriented ? agreement(triangles, ft, c.map) : 0.5;
            starts.push_back(std::move(c));
        }
    } else {
        starts = alignmentStarts(gs, gt, triangles, ft, oriented, out.candidates);
    }

    // With orientation, the EM's likelihood also weighs how each correspondence keeps the
    // turning sense of its neighbours' images: P ∝ exp(−d_iso − w·turned), w = the option.
    const double w = oriented ? options.orientation_weight : 0.0;
    std::vector<std::size_t> first(std::size_t(n) + 1, 0);
    for (const Triangle& t : triangles) ++first[std::size_t(t.i) + 1];
    for (std::size_t i = 0; i < std::size_t(n); ++i) first[i + 1] += first[i];
    std::vector<std::vector<int>> near(static_cast<std::size_t>(n));
    for (int t = 0; t < int(n); ++t) near[std::size_t(t)] = nearestOf(gt, t, 16);
    const auto objective = [&](const std::vector<int>& m) {
        const double d = isometricDistortion(gs, gt, m);
        return w > 0.0 ? d + w * (1.0 - agreement(triangles, ft, m)) : d;
    };
    const auto em = [&](Candidate c) {
        std::vector<int> map = c.map;
        double J = objective(map);
        int it = 0;
        for (; it < options.max_iterations; ++it) {
            Eigen::MatrixXd cost = distortionCosts(gs, gt, map);
            if (w > 0.0) cost += w * orientationCosts(triangles, first, ft, map);
            std::vector<int> next = solveAssignment(cost).column;
            greedySwaps(gs, gt, near, next, 3);
            const double Jn = objective(next);
            if (next == map || Jn >= J - 1e-12) break;
            map = std::move(next);
            J = Jn;
        }
        Candidate r;
        r.d_iso = isometricDistortion(gs, gt, map);
        r.map = std::move(map);
        r.iterations = it;
        r.orientation = oriented ? agreement(triangles, ft, r.map) : 0.5;
        return r;
    };
    // Every start runs to convergence (in parallel; collected in order); the lowest D_iso wins,
    // among the orientation-keeping results when there are any.
    std::vector<Candidate> finals(starts.size());
    tbb::parallel_for(std::size_t(0), starts.size(), [&](std::size_t k) { finals[k] = em(starts[k]); });
    Candidate result;
    bool have = false, haveKept = false;
    for (std::size_t k = 0; k < starts.size(); ++k) {
        const Candidate& start = starts[k];
        Candidate& r = finals[k];
        const bool kept = r.orientation > 0.5;
        if (std::find_if(out.alternatives.begin(), out.alternatives.end(),
                         [&](const SampleMatch::Alternative& a) { return a.map == r.map; }) == out.alternatives.end())
            out.alternatives.push_back({r.map, r.d_iso, r.orientation});
        const bool better = !have || (kept && !haveKept) || (kept == haveKept && r.d_iso < result.d_iso);
        if (better) {
            out.initial_d_iso = start.d_iso;
            result = std::move(r);
            have = true;
            haveKept = kept;
        }
    }
    std::stable_sort(out.alternatives.begin(), out.alternatives.end(),
                     [](const auto& a, const auto& b) { return a.d_iso < b.d_iso; });
    out.map = std::move(result.map);
    out.d_iso = result.d_iso;
    out.iterations = result.iterations;
    out.orientation = result.orientation;
    return out;
}

namespace {

std::vector<Eigen::Vector3d> vertexNormals(const Mesh& mesh) {
    std::vector<Eigen::Vector3d> n(mesh.vertices.size(), Eigen::Vector3d::Zero());
    for (const auto& t : mesh.faces) {
        const Eigen::Vector3d c =
            (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
        for (int v : t) n[std::size_t(v)] += c; // area-weighted
    }
    for (auto& v : n) {
        const double len = v.norm();
        if (len > 0.0) v /= len;
    }
    return n;
}

/// One side of the problem: samples, their normalised distances, their frames.
struct Side {
    Samples samples;
    Eigen::MatrixXd between;   ///< for the EM: geodesic or biharmonic, over their maximum
    SampleDistances geodesic;  ///< for the dense map, over the geodesic diameter
    double diameter = 1.0;     ///< geodesic
    SampleFrames frames;
};

/// Distances over their largest finite value (returned).
double normalise(SampleDistances& d) {
    float top = 0.0f;
    for (Eigen::Index k = 0; k < d.rows.size(); ++k)
        if (std::isfinite(d.rows.data()[k])) top = std::max(top, d.rows.data()[k]);
    const double scale = top > 0.0f ? double(top) : 1.0;
    d.between /= scale;
    d.rows /= float(scale);
    return scale;
}

void check(const Mesh& mesh, const char* which) {
    if (mesh.vertices.size() < 4 || mesh.faces.empty())
        throw std::invalid_argument(std::string("matchMeshes: the ") + which + " mesh has too few vertices or no faces");
}

double seconds(std::chrono::steady_clock::time_point& t) {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - t).count();
    t = now;
    return s;
}

} // namespace

namespace {

/// The component with the most faces, with the original index of each of its vertices.
struct Piece {
    Mesh mesh;
    std::vector<int> original;
    bool whole = true; ///< the input is its own main piece (mesh and original left empty)
};

Piece mainPiece(const Mesh& mesh) {
    Piece p;
    int count = 0;
    const std::vector<int> label = faceComponents(mesh, &count);
    if (count <= 1) {
        std::vector<char> used(mesh.vertices.size(), 0);
        for (const auto& t : mesh.faces)
            for (int v : t) used[std::size_t(v)] = 1;
        if (std::all_of(used.begin(), used.end(), [](char u) { return u != 0; })) return p; // whole: no copy
    }
    std::vector<std::size_t> size(std::size_t(std::max(count, 1)), 0);
    for (int l : label) ++size[std::size_t(l)];
    const int keep = int(std::max_element(size.begin(), size.end()) - size.begin());
    std::vector<int> index(mesh.vertices.size(), -1);
    for (std::size_t f = 0; f < mesh.faces.size(); ++f)
        if (label[f] == keep)
            for (int v : mesh.faces[f]) index[std::size_t(v)] = 0;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
        if (index[v] == 0) {
            index[v] = int(p.original.size());
            p.original.push_back(int(v));
            p.mesh.vertices.push_back(mesh.vertices[v]);
        }
    for (std::size_t f = 0; f < mesh.faces.size(); ++f)
        if (label[f] == keep) {
            const auto& t = mesh.faces[f];
            p.mesh.faces.push_back({index[std::size_t(t[0])], index[std::size_t(t[1])], index[std::size_t(t[2])]});
        }
    p.whole = false;
    return p;
}

Match matchConnected(const Mesh& source, const Mesh& target, const MatchOptions& options);

} // namespace

const char* distanceName(DistanceKind kind) { return kind == DistanceKind::Geodesic ? "geodesic" : "biharmonic"; }

DistanceKind parseDistance(const std::string& name) {
    if (name == "geodesic") return DistanceKind::Geodesic;
    if (name == "biharmonic") return DistanceKind::Biharmonic;
    throw InputError(name + ": expected geodesic or biharmonic");
}

Match matchMeshes(const Mesh& source, const Mesh& target, const MatchOptions& options) {
    check(source, "source");
    check(target, "target");
    const Piece ps = mainPiece(source), pt = mainPiece(target);
    if (ps.whole && pt.whole) return matchConnected(source, target, options);
    // Match the largest pieces; vertices elsewhere take the image of the nearest matched one.
    const Mesh& ms = ps.whole ? source : ps.mesh;
    const Mesh& mt = pt.whole ? target : pt.mesh;
    check(ms, "source");
    check(mt, "target");
    const auto sourceIndex = [&](int v) { return ps.whole ? v : ps.original[std::size_t(v)]; };
    const auto targetIndex = [&](int v) { return pt.whole ? v : pt.original[std::size_t(v)]; };
    Match m = matchConnected(ms, mt, options);
    for (int& v : m.source_samples) v = sourceIndex(v);
    for (int& v : m.target_samples) v = targetIndex(v);
    for (int& v : m.anchor_images) v = targetIndex(v);
    std::vector<int> dense(source.vertices.size(), -1);
    for (std::size_t k = 0; k < ms.vertices.size(); ++k) dense[std::size_t(sourceIndex(int(k)))] = targetIndex(m.dense[k]);
    std::vector<int> others;
    for (std::size_t v = 0; v < source.vertices.size(); ++v)
        if (dense[v] < 0) others.push_back(int(v));
    const std::vector<int> nearest = closestVertices(source, others, ms);
    for (std::size_t k = 0; k < others.size(); ++k)
        dense[std::size_t(others[k])] = dense[std::size_t(sourceIndex(nearest[std::size_t(k)]))];
    m.dense = std::move(dense);
    return m;
}

namespace {

Match matchResolution(const Mesh& source, const Mesh& target, const MatchOptions& options, bool seedOnly = false);

/// Meshes much finer than their samples need are matched on decimated copies (40 vertices
/// per sample: the sampling radius still spans about 3 coarse edges), and the map is carried
/// back: a source vertex takes the image of the coarse vertex it was merged into. On two
/// 50K-vertex surfaces with 280 samples this is most of the difference between 13 s and a
/// few seconds; meshes up to 2.5 times the coarse size are matched as they are, and so are
/// non-manifold ones up to MatchOptions::whole_non_manifold vertices.
Match matchConnected(const Mesh& source, const Mesh& target, const MatchOptions& options) {
    const int count = options.samples > 0 ? options.samples
                                          : defaultSampleCount(std::max(source.vertices.size(), target.vertices.size()));
    const std::size_t coarse = std::size_t(std::max(0, options.vertices_per_sample)) * std::size_t(count);
    const auto needs = [&](const Mesh& m) { return coarse > 0 && double(m.vertices.size()) > 2.5 * double(coarse); };
    if (!needs(source) && !needs(target)) return matchResolution(source, target, options);
    if (options.on_stage) options.on_stage("decimate");
    auto clock = std::chrono::steady_clock::now();
    Decimation ds, dt;
    const auto lock = [&](const Mesh& m) { return m.vertices.size() > options.whole_non_manifold; };
    tbb::parallel_invoke(
        [&] { ds = needs(source) ? decimate(source, coarse, lock(source)) : decimate(source, source.vertices.size()); },
        [&] { dt = needs(target) ? decimate(target, coarse, lock(target)) : decimate(target, target.vertices.size()); });
    const double decimating = seconds(clock);
    if (!ds.decimated && !dt.decimated) return matchResolution(source, target, options);
    MatchOptions o = options;
    o.samples = count;
    Match m = matchResolution(ds.mesh, dt.mesh, o, true);
    for (int& v : m.source_samples) v = ds.original[std::size_t(v)];
    for (int& v : m.target_samples) v = dt.original[std::size_t(v)];
    for (int& v : m.anchor_images) v = dt.original[std::size_t(v)];
    m.coarse_source_vertices = ds.mesh.vertices.size();
    m.coarse_target_vertices = dt.mesh.vertices.size();
    m.seconds.decimate = decimating;
    if (!options.full_resolution_dense) {
        std::vector<int> dense(source.vertices.size());
        for (std::size_t v = 0; v < dense.size(); ++v)
            dense[v] = dt.original[std::size_t(m.dense[std::size_t(ds.representative[v])])];
        m.dense = std::move(dense);
        return m;
    }
    // The dense fit again at full resolution, from the anchors the coarse fit placed, with
    // distances only as far as the fit looks (3.5 sampling radii: beyond the 12 nearest
    // anchors), which costs a few full marches per mesh. Vertices it does not reach keep the
    // image of the coarse vertex they were merged into.
    clock = std::chrono::steady_clock::now();
    const double reach = 3.5 * std::max(m.source_radius, m.target_radius);
    NearDistances rs, rt;
    tbb::parallel_invoke([&] { rs = GeodesicSolver(source).nearDistances(m.source_samples, reach); },
                         [&] { rt = GeodesicSolver(target).nearDistances(m.anchor_images, reach); });
    for (float& d : rs.distance) d /= float(m.source_diameter);
    for (float& d : rt.distance) d /= float(m.target_diameter);
    // Candidates for v: the target vertices merged into the coarse image of v's coarse vertex
    // or into that image's coarse neighbours.
    std::vector<std::vector<int>> members(dt.mesh.vertices.size()), candidates(dt.mesh.vertices.size());
    for (std::size_t w = 0; w < dt.representative.size(); ++w) members[std::size_t(dt.representative[w])].push_back(int(w));
    const VertexNeighbours ring(dt.mesh);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, dt.mesh.vertices.size(), 256), [&](const auto& range) {
        std::vector<int> around;
        for (std::size_t c = range.begin(); c != range.end(); ++c) {
            // Two coarse rings: a seed from anchors that were not moved can be off by more than one.
            around.assign(ring[c].begin(), ring[c].end());
            around.push_back(int(c));
            for (int a : ring[c]) around.insert(around.end(), ring[std::size_t(a)].begin(), ring[std::size_t(a)].end());
            std::sort(around.begin(), around.end());
            around.erase(std::unique(around.begin(), around.end()), around.end());
            for (int a : around)
                candidates[c].insert(candidates[c].end(), members[std::size_t(a)].begin(), members[std::size_t(a)].end());
            std::sort(candidates[c].begin(), candidates[c].end());
        }
    });
    std::vector<int> group(source.vertices.size());
    for (std::size_t v = 0; v < group.size(); ++v) group[v] = m.dense[std::size_t(ds.representative[v])];
    DenseMapOptions dense;
    dense.anchors = options.dense_anchors;
    std::vector<int> fine = denseMapAmong(rs, rt, group, candidates, dense);
    for (std::size_t v = 0; v < fine.size(); ++v)
        if (fine[v] < 0) fine[v] = dt.original[std::size_t(group[v])];
    m.dense = std::move(fine);
    m.seconds.dense += seconds(clock);
    m.coarse_source_vertices = ds.mesh.vertices.size();
    m.coarse_target_vertices = dt.mesh.vertices.size();
    m.seconds.decimate = decimating;
    return m;
}

Match matchResolution(const Mesh& source, const Mesh& target, const MatchOptions& options, bool seedOnly) {
    const auto stage = [&](const char* name) {
        if (options.on_stage) options.on_stage(name);
    };
    Match out;
    auto clock = std::chrono::steady_clock::now();

    stage("sample");
    const GeodesicSolver gs(source), gt(target);
    int count = options.samples > 0 ? options.samples
                                    : defaultSampleCount(std::max(source.vertices.size(), target.vertices.size()));
    count = int(std::min<std::size_t>({std::size_t(count), source.vertices.size(), target.vertices.size()}));
    Side S, T;
    S.samples = farthestPointSamples(gs, source.vertices.size(), count, extremeVertex(source));
    T.samples = farthestPointSamples(gt, target.vertices.size(), count, extremeVertex(target));
    count = int(std::min(S.samples.vertices.size(), T.samples.vertices.size()));
    S.samples.vertices.resize(std::size_t(count));
    T.samples.vertices.resize(std::size_t(count));
    out.source_samples = S.samples.vertices;
    out.target_samples = T.samples.vertices;
    out.source_radius = S.samples.radius;
    out.target_radius = T.samples.radius;
    out.seconds.sampling = seconds(clock);

    stage(options.distance == DistanceKind::Biharmonic ? "biharmonic distances" : "geodesic distances");
    for (auto [side, mesh, solver] : {std::tuple{&S, &source, &gs}, std::tuple{&T, &target, &gt}}) {
        // The dense map always fits geodesic distances: biharmonic ones are blurred below
        // the wavelength of the last eigenfunction kept, which is longer than the spacing
        // of the samples (FAUST_r, 100 pairs: about 4 spacings).
        side->geodesic = solver->sampleDistances(side->samples.vertices);
        side->diameter = normalise(side->geodesic);
        if (options.distance == DistanceKind::Biharmonic) {
            SampleDistances b = BiharmonicDistance(*mesh, options.eigenpairs).sampleDistances(side->samples.vertices);
            normalise(b);
            side->between = std::move(b.between);
        } else {
            side->between = side->geodesic.between;
        }
        const auto normals = vertexNormals(*mesh);
        for (int v : side->samples.vertices) {
            side->frames.position.push_back(mesh->vertices[std::size_t(v)]);
            side->frames.normal.push_back(normals[std::size_t(v)]);
        }
    }
    out.source_diameter = S.diameter;
    out.target_diameter = T.diameter;
    out.seconds.distances = seconds(clock);

    stage("match samples");
    const SampleMatch sm = matchSamples(S.between, T.between, S.frames, T.frames, options);
    out.sample_map = sm.map;
    out.d_iso = sm.d_iso;
    out.initial_d_iso = sm.initial_d_iso;
    out.iterations = sm.iterations;
    out.candidates = sm.candidates;
    out.orientation = sm.orientation;
    out.seconds.em = seconds(clock);

    stage("dense map");
    // The EM results within 15% of the best D_iso, one per family, are each made dense, their
    // anchors moved to where the dense fit puts the source samples (which removes the offset
    // between the two sample sets), and scored again with the D_iso of the moved anchors:
    // less noisy than the samples' own, it separates a map from a near-isometric turn (front
    // to back on a body, which keeps the orientation) more often than the EM's D_iso does.
    DenseMapOptions dense;
    dense.anchors = options.dense_anchors;
    struct Refined {
        std::vector<int> dense, anchors;
        double d_iso = 0.0;
    };
    // With `full` false (one family, and the map only seeds a full-resolution fit) the moved
    // anchors are all that is needed, not their distances.
    const auto refine = [&](const std::vector<int>& map, bool full) {
        DistanceRows images(T.geodesic.rows.rows(), T.geodesic.rows.cols());
        for (int k = 0; k < count; ++k) images.row(k) = T.geodesic.rows.row(map[std::size_t(k)]);
        const std::vector<int> first = denseMap(S.geodesic.rows, images, dense);
        Refined r;
        for (int v : S.samples.vertices) r.anchors.push_back(first[std::size_t(v)]);
        if (!full) {
            r.dense = first;
            return r;
        }
        SampleDistances moved = gt.sampleDistances(r.anchors);
        moved.between /= T.diameter;
        moved.rows /= float(T.diameter);
        std::vector<int> identity(static_cast<std::size_t>(count));
        std::iota(identity.begin(), identity.end(), 0);
        r.d_iso = isometricDistortion(S.geodesic.between, moved.between, identity);
        r.dense = denseMap(S.geodesic.rows, moved.rows, dense);
        return r;
    };
    std::vector<const SampleMatch::Alternative*> close;
    const bool anyKept = std::any_of(sm.alternatives.begin(), sm.alternatives.end(),
                                     [](const auto& a) { return a.orientation > 0.5; });
    double bestD = std::numeric_limits<double>::infinity();
    for (const auto& a : sm.alternatives)
        if (!anyKept || a.orientation > 0.5) bestD = std::min(bestD, a.d_iso);
    // One candidate per family: EM results that share most assignments are the same map up to
    // local slips, while a near-isometric flip (front/back on a body) shares almost none.
    const auto shared = [](const std::vector<int>& x, const std::vector<int>& y) {
        std::size_t same = 0;
        for (std::size_t k = 0; k < x.size(); ++k) same += x[k] == y[k];
        return double(same) / double(std::max<std::size_t>(1, x.size()));
    };
    for (const auto& a : sm.alternatives) {
        if ((anyKept && a.orientation <= 0.5) || a.d_iso > 1.15 * bestD || close.size() >= 4) continue;
        if (std::none_of(close.begin(), close.end(), [&](const auto* c) { return shared(c->map, a.map) > 0.5; }))
            close.push_back(&a);
    }
    out.families = int(close.size());
    std::vector<Refined> refined;
    for (const auto* a : close) refined.push_back(refine(a->map, close.size() > 1 || !seedOnly));
    // The winner minimises D_iso of the moved anchors + 0.01 × (fraction of sample triangles
    // turned). Measured over 19 FAUST_r/TOSCA_r pairs at 80 and 150 samples (38 runs with
    // one to four families each), the mean error with symmetry allowed of the chosen map was
    // 0.1202 by the moved D_iso alone, 0.1184 with 0.01, 0.1183 with 0.03 (which however
    // turned 007->019 of the six dev pairs), 0.1424 by the EM's D_iso; best possible 0.0994.
    const double w = S.frames.position.empty() || !options.orientation ? 0.0 : 0.01;
    Refined best;
    int chosen = -1;
    double bestJ = std::numeric_limits<double>::infinity();
    std::vector<double> J(close.size());
    for (std::size_t c = 0; c < close.size(); ++c) {
        J[c] = refined[c].d_iso + w * (1.0 - close[c]->orientation);
        if (J[c] < bestJ) bestJ = J[c], chosen = int(c);
    }
    std::vector<std::size_t> others;
    for (std::size_t c = 0; c < close.size(); ++c)
        if (int(c) != chosen) others.push_back(c);
    std::stable_sort(others.begin(), others.end(), [&](std::size_t x, std::size_t y) { return J[x] < J[y]; });
    for (std::size_t c : others) out.other_sample_maps.push_back(close[c]->map);
    if (chosen >= 0) {
        best = std::move(refined[std::size_t(chosen)]);
        out.sample_map = close[std::size_t(chosen)]->map;
        out.d_iso = close[std::size_t(chosen)]->d_iso;
        out.orientation = close[std::size_t(chosen)]->orientation;
    }
    if (close.empty()) best = refine(sm.map, !seedOnly);
    out.refined_d_iso = best.d_iso;
    out.anchor_images = best.anchors;
    out.dense = std::move(best.dense);
    out.seconds.dense = seconds(clock);
    return out;
}

} // namespace

} // namespace topomatch
