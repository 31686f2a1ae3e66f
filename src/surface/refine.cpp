// Smooth-shell refinement of a dense map on the input meshes (see refine.h).
#include "topomatch/refine.h"

#include "topomatch/biharmonic.h"
#include "topomatch/decimate.h"
#include "topomatch/errors.h"

#include <Eigen/Dense>
#include <nanoflann.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <stdexcept>
#include <tuple>

namespace topomatch {

RefineMethod parseRefineMethod(const std::string& name) {
    if (name == "shells") return RefineMethod::Shells;
    if (name == "none") return RefineMethod::None;
    throw InputError("--refine " + name + ": expected shells or none");
}

const char* refineMethodName(RefineMethod method) { return method == RefineMethod::Shells ? "shells" : "none"; }

std::string winningStart(const Refinement& r) {
    for (const auto& h : r.hypotheses)
        if (h.won) return h.name;
    return "";
}

FinalistChoice chooseFinalist(const std::vector<double>& forward, const std::vector<std::vector<double>>& reverse,
                              const std::vector<std::size_t>& order) {
    const std::size_t n = forward.size();
    if (n == 0 || reverse.size() != n || order.size() != n)
        throw std::invalid_argument("chooseFinalist: forward, reverse and order differ in length or are empty");
    FinalistChoice c;
    c.kept_reverse.assign(n, 0);
    c.fit.resize(n);
    for (std::size_t f = 0; f < n; ++f) {
        c.fit[f] = forward[f];
        for (std::size_t e = 0; e < reverse[f].size(); ++e)
            if (reverse[f][e] < reverse[f][c.kept_reverse[f]] - 1e-6) c.kept_reverse[f] = e;
        if (!reverse[f].empty()) c.fit[f] = std::min(c.fit[f], reverse[f][c.kept_reverse[f]]);
    }
    const double least = *std::min_element(c.fit.begin(), c.fit.end());
    std::size_t chosen = n;
    for (std::size_t at = 0; at < n; ++at)
        if (c.fit[at] <= least + 1e-6 && (chosen == n || order[at] < order[chosen])) chosen = at;
    c.winner = chosen;
    c.reversed = !reverse[chosen].empty() && reverse[chosen][c.kept_reverse[chosen]] < forward[chosen];
    return c;
}

namespace {

using Clock = std::chrono::steady_clock;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// A finalist's map counts as another map when it lies farther than this from the winner's
/// (mass-weighted mean distance on the target, unit area; on the 240 TOPKIDS dev pairs the
/// fewest of the other finalists' distances lie between 0.075 and 0.1),
/// and the choice as uncertain when such a map fits within this share of the winner's energy.
/// Both chosen on the 240 ordered TOPKIDS dev pairs (EXPERIMENTS.md); they change no map.
constexpr double kRivalDistance = 0.1;
constexpr double kUncertainMargin = 0.05;

/// A mesh as the alignment sees it: scaled to unit area about its centroid, decimated when
/// fine, with an M-orthonormal eigenbasis of the decimated copy (column 0 constant).
struct Shape {
    Mesh full;              ///< the input, normalised (vertex order kept)
    Decimation dec;         ///< dec.mesh: the mesh aligned
    Eigen::MatrixXd X;      ///< its positions, n×3
    Eigen::VectorXd mass;   ///< lumped, summing to 1
    Eigen::MatrixXd phi;    ///< n×K
    Eigen::VectorXd lambda; ///< K, ascending (0 for the constants)
    Eigen::SparseMatrix<double> L; ///< cotangent Laplacian of dec.mesh (Φᵀ L Φ = Λ)
};

/// A shape of the mesh normalised (area-weighted centre at the origin, unit area): `full` only;
/// prepareShapes() adds the copies.
Shape normalisedCopy(const Mesh& mesh, const char* which) {
    if (mesh.vertices.size() < 4 || mesh.faces.empty())
        throw InputError(std::string("refine: the ") + which + " mesh has fewer than 4 vertices or no faces");
    Shape s;
    s.full = mesh;
    const Eigen::VectorXd m = lumpedMass(mesh);
    const double area = m.sum();
    if (!(area > 0.0) || !std::isfinite(area)) throw InputError(std::string("refine: the ") + which + " mesh has no area");
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) centre += m(Eigen::Index(v)) * mesh.vertices[v];
    centre /= area;
    const double scale = 1.0 / std::sqrt(area);
    for (auto& p : s.full.vertices) p = (p - centre) * scale;
    return s;
}

/// The shape's eigenpairs on its copy `s.dec` (and the copy's positions, masses, Laplacian).
void describeCopy(Shape& s, int eigenpairs) {
    const Mesh& w = s.dec.mesh;
    const Eigen::Index n = Eigen::Index(w.vertices.size());
    s.X.resize(n, 3);
    for (Eigen::Index v = 0; v < n; ++v) s.X.row(v) = w.vertices[std::size_t(v)].transpose();
    s.mass = lumpedMass(w);
    s.mass = s.mass.cwiseMax(1e-12 * s.mass.maxCoeff());
    s.mass /= s.mass.sum();

    const int K = std::max(1, std::min<int>(eigenpairs, int(n) - 3));
    // An alignment basis needs no more than six digits; the tighter default costs restarts.
    const LaplaceEigenpairs e = laplaceEigenpairs(w, K, 1e-6);
    s.L = cotanLaplacian(w);
    // The constant, then the eigenvectors, made M-orthonormal (several components make the
    // dropped constant one of several null vectors; Gram–Schmidt keeps the span clean).
    Eigen::MatrixXd basis(n, e.vectors.cols() + 1);
    basis.col(0).setOnes();
    basis.rightCols(e.vectors.cols()) = e.vectors;
    Eigen::VectorXd values(basis.cols());
    values(0) = 0.0;
    values.tail(e.values.size()) = e.values; // the copy has about unit area: values for unit area
    Eigen::Index kept = 0;
    for (Eigen::Index c = 0; c < basis.cols(); ++c) {
        Eigen::VectorXd v = basis.col(c);
        for (int pass = 0; pass < 2 && kept > 0; ++pass)
            v -= basis.leftCols(kept) * (basis.leftCols(kept).transpose() * s.mass.cwiseProduct(v));
        const double norm = std::sqrt(v.dot(s.mass.cwiseProduct(v)));
        if (!(norm > 1e-6)) continue; // a null vector already spanned (several components)
        basis.col(kept) = v / norm;
        values(kept) = values(c);
        ++kept;
    }
    s.phi = basis.leftCols(kept);
    s.lambda = values.head(kept);
}

/// The shape's two copies for the refinement: decimated to `fine` and to `coarse` vertices in
/// one run of decimate() (the same copies as two runs), with `finePairs` and `coarsePairs`
/// eigenpairs. The alignment's cost follows a copy's size: it must reach it on fine meshes too
/// (persist).
std::pair<Shape, Shape> prepareShapes(const Mesh& mesh, std::size_t fine, std::size_t coarse, int finePairs, int coarsePairs,
                                      const char* which) {
    std::pair<Shape, Shape> out;
    out.first = normalisedCopy(mesh, which);
    std::vector<Decimation> copies = decimate(out.first.full, {fine, coarse}, true, true);
    out.second.full = out.first.full;
    out.first.dec = std::move(copies[0]);
    out.second.dec = std::move(copies[1]);
    describeCopy(out.first, finePairs);
    describeCopy(out.second, coarsePairs);
    return out;
}

/// Area-weighted vertex normals of `mesh`'s faces at positions P. A face of next to no area in
/// the mesh's own positions is left out (moved, it would turn any way), and a vertex none of
/// whose faces is left takes the normalised sum of its neighbours' normals, breadth first
/// (zero for a vertex in no face).
RowMatrix vertexNormals(const Mesh& mesh, const Eigen::MatrixXd& P) {
    std::vector<double> area(mesh.faces.size());
    double largest = 0.0;
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
        const auto& t = mesh.faces[f];
        area[f] = (mesh.vertices[std::size_t(t[1])] - mesh.vertices[std::size_t(t[0])])
                      .cross(mesh.vertices[std::size_t(t[2])] - mesh.vertices[std::size_t(t[0])])
                      .norm();
        largest = std::max(largest, area[f]);
    }
    RowMatrix N = RowMatrix::Zero(P.rows(), 3);
    std::vector<char> inFace(std::size_t(P.rows()), 0), known(std::size_t(P.rows()), 0);
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
        const auto& t = mesh.faces[f];
        for (int v : t) inFace[std::size_t(v)] = 1;
        if (area[f] <= 1e-12 * largest) continue;
        const Eigen::Vector3d a = P.row(t[0]), b = P.row(t[1]), c = P.row(t[2]);
        const Eigen::Vector3d n = (b - a).cross(c - a);
        for (int v : t) N.row(v) += n.transpose(), known[std::size_t(v)] = 1;
    }
    for (Eigen::Index v = 0; v < N.rows(); ++v) {
        const double len = N.row(v).norm();
        if (len > 0.0) N.row(v) /= len;
    }
    if (std::equal(inFace.begin(), inFace.end(), known.begin())) return N;
    // The others outwards from those, each from its neighbours nearer them.
    const VertexNeighbours around(mesh);
    const BreadthFirst order = breadthFirst(around, known);
    for (int v : order.reached) {
        Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
        for (int w : around[std::size_t(v)])
            if (order.depth[std::size_t(w)] >= 0 && order.depth[std::size_t(w)] < order.depth[std::size_t(v)]) sum += N.row(w);
        if (sum.norm() > 0.0) N.row(v) = sum.normalized();
    }
    return N;
}

/// Rows of a row-major matrix as nanoflann points.
struct Points {
    const RowMatrix* m = nullptr;
    std::size_t kdtree_get_point_count() const { return std::size_t(m->rows()); }
    double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*m)(Eigen::Index(i), Eigen::Index(d)); }
    template <class B> bool kdtree_get_bbox(B&) const { return false; }
};
/// A k-d tree over rows of D columns (D = −1: any number). A fixed D lets the compiler unroll
/// the distance loop and keeps the search's per-query distances off the heap: the same sums in
/// the same order, so the same nearest rows and distances to the bit.
class RowSearch {
public:
    virtual ~RowSearch() = default;
    virtual std::size_t knn(const double* query, std::size_t k, std::size_t* index, double* squaredDistance) const = 0;
    /// The nearest row closer than √bound (squared distance below `bound`); false if none is.
    virtual bool nearestBelow(const double* query, double bound, std::size_t* index, double* squaredDistance) const = 0;
};

/// nanoflann's result set for the one nearest row, with the search bounded from the start:
/// what KNNResultSet(1) does, but with `worst` below the largest double at first.
struct BoundedNearest {
    double worst;
    std::size_t index = 0;
    bool found = false;
    std::size_t size() const { return found ? 1 : 0; }
    bool full() const { return found; }
    bool addPoint(double dist, std::size_t i) {
        if (dist < worst) worst = dist, index = i, found = true; // the first of equals stays, as there
        return true;
    }
    double worstDist() const { return worst; }
};

template <int D> class FixedRowSearch final : public RowSearch {
public:
    explicit FixedRowSearch(const Points& points)
        : points_(points),
          // Leaves of 20: in 16 dimensions about 10% faster to build and search than of 12,
          // and the same nearest rows (an exact search either way).
          tree_(int(points.m->cols()), points_, nanoflann::KDTreeSingleIndexAdaptorParams(20)) {
        tree_.buildIndex();
    }
    std::size_t knn(const double* query, std::size_t k, std::size_t* index, double* squaredDistance) const override {
        return tree_.knnSearch(query, k, index, squaredDistance);
    }
    bool nearestBelow(const double* query, double bound, std::size_t* index, double* squaredDistance) const override {
        BoundedNearest result{bound};
        tree_.findNeighbors(result, query, nanoflann::SearchParams());
        *index = result.index;
        *squaredDistance = result.worst;
        return result.found;
    }

private:
    Points points_;
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Points>, Points, D, std::size_t> tree_;
};

/// A k-d tree over the rows of a matrix, which it keeps (neither copied nor moved: the tree
/// points into it).
class RowTree {
public:
    explicit RowTree(RowMatrix rows) : rows_(std::move(rows)) {
        const Points points{&rows_};
        // The widths the rounds use at the defaults: [position, normal] and with 10, 5, 7 or 8
        // spectral coordinates.
        switch (rows_.cols()) {
        case 6: search_ = std::make_unique<FixedRowSearch<6>>(points); break;
        case 11: search_ = std::make_unique<FixedRowSearch<11>>(points); break;
        case 13: search_ = std::make_unique<FixedRowSearch<13>>(points); break;
        case 14: search_ = std::make_unique<FixedRowSearch<14>>(points); break;
        case 16: search_ = std::make_unique<FixedRowSearch<16>>(points); break;
        default: search_ = std::make_unique<FixedRowSearch<-1>>(points); break;
        }
    }
    RowTree(const RowTree&) = delete;
    RowTree& operator=(const RowTree&) = delete;

    const RowMatrix& rows() const { return rows_; }

    /// The k nearest rows to `query` (k ≤ rows), nearest first; returns how many were found.
    std::size_t nearest(const double* query, std::size_t k, std::size_t* index, double* squaredDistance) const {
        return search_->knn(query, k, index, squaredDistance);
    }

    /// For each row of `queries`, the nearest row and the distance to it. `hint` (optional, a
    /// row for each query, e.g. the last round's match) only speeds the search up: the search
    /// starts bounded by a little more than the distance to the hinted row, so it skips what
    /// lies farther, and still visits the rows in the order it would have and keeps the first
    /// of equals, so it finds the same row (the nearest) at the same distance to the bit.
    void nearest(const RowMatrix& queries, std::vector<int>& index, std::vector<double>& distance,
                 const std::vector<int>& hint = {}) const {
        index.assign(std::size_t(queries.rows()), 0);
        distance.assign(std::size_t(queries.rows()), 0.0);
        const bool hinted = hint.size() == std::size_t(queries.rows());
        tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, queries.rows(), 64), [&](const auto& r) {
            for (Eigen::Index q = r.begin(); q < r.end(); ++q) {
                std::size_t at = 0;
                double d2 = 0.0;
                const int h = hinted ? hint[std::size_t(q)] : -1;
                bool found = false;
                if (h >= 0 && h < rows_.rows()) {
                    // A relative margin far above the rounding of nanoflann's sums and bounds.
                    const double bound = (rows_.row(h) - queries.row(q)).squaredNorm() * (1.0 + 1e-9) + 1e-300;
                    found = search_->nearestBelow(queries.row(q).data(), bound, &at, &d2);
                }
                if (!found) search_->knn(queries.row(q).data(), 1, &at, &d2);
                index[std::size_t(q)] = int(at);
                distance[std::size_t(q)] = std::sqrt(std::max(d2, 0.0));
            }
        });
    }

private:
    RowMatrix rows_;
    std::unique_ptr<const RowSearch> search_;
};

/// The target's half of a round at shell k, the same for every start: the target's positions
/// (its shell, or the mesh itself for the last rounds) and its product-space rows in a k-d tree,
/// without spectral coordinates (a start's first round, before it has a C) or with s of them.
struct TargetRows {
    Eigen::MatrixXd positions;
    std::unique_ptr<const RowTree> plain, spectral;
};

TargetRows targetRows(const Shape& t, int k, bool detail, bool plain, const RefineOptions& o) {
    TargetRows out;
    const auto Qk = t.phi.leftCols(k);
    out.positions = detail ? t.X : Eigen::MatrixXd(Qk * (Qk.transpose() * (t.mass.asDiagonal() * t.X)));
    const RowMatrix normals = vertexNormals(t.dec.mesh, out.positions);
    const auto rows = [&](int s) {
        RowMatrix f(out.positions.rows(), 6 + s);
        f.leftCols(3) = out.positions;
        f.middleCols(3, 3) = o.normal_weight * normals;
        if (s > 0) f.rightCols(s) = o.spectral_weight * t.phi.middleCols(1, s);
        return std::make_unique<const RowTree>(std::move(f));
    };
    if (plain) out.plain = rows(0);
    out.spectral = rows(std::min<int>(o.spectral_dimensions, k - 1));
    return out;
}

/// targetRows() of every shell of a schedule and of the mesh itself, made once for all the
/// starts aligned on one pair of copies.
class TargetSide {
public:
    TargetSide(const Shape& t, const std::vector<int>& shells, const RefineOptions& o) : shells_(shells) {
        rows_.resize(shells.size() + 1);
        tbb::parallel_for(std::size_t(0), rows_.size(), [&](std::size_t i) {
            const bool detail = i == shells.size();
            rows_[i] = targetRows(t, detail ? shells.back() : shells[i], detail, i == 0, o);
        });
    }
    /// The schedule the rows were made for: the alignments run it.
    const std::vector<int>& shells() const { return shells_; }
    /// The tree of shell k (detail: of the mesh itself), without spectral coordinates when
    /// `plain` (made for the first shell only), and the target's positions there.
    const RowTree& tree(int k, bool detail, bool plain, const Eigen::MatrixXd** positions) const {
        const auto at = std::find(shells_.begin(), shells_.end(), k);
        const std::size_t i = detail ? rows_.size() - 1 : std::size_t(at - shells_.begin());
        if ((detail ? k != shells_.back() : at == shells_.end()) || (plain && !rows_[i].plain))
            throw std::logic_error("refine: a round outside the target's schedule");
        *positions = &rows_[i].positions;
        return plain ? *rows_[i].plain : *rows_[i].spectral;
    }

private:
    std::vector<int> shells_;
    std::vector<TargetRows> rows_;
};

/// The rotation (det +1) nearest to H = U Σ Vᵀ: U D Vᵀ, D flipping the last axis if needed.
Eigen::Matrix3d properRotation(const Eigen::Matrix3d& H) {
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
    D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
    return svd.matrixU() * D * svd.matrixV().transpose();
}

/// The rotation R (det +1) and translation t minimising Σ w |R p + t − q|².
void weightedKabsch(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                    const std::vector<double>& w, Eigen::Matrix3d& R, Eigen::Vector3d& t) {
    double total = 0.0;
    Eigen::Vector3d cp = Eigen::Vector3d::Zero(), cq = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < p.size(); ++k) total += w[k], cp += w[k] * p[k], cq += w[k] * q[k];
    if (!(total > 0.0)) {
        R.setIdentity();
        t.setZero();
        return;
    }
    cp /= total;
    cq /= total;
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    for (std::size_t k = 0; k < p.size(); ++k) H += w[k] * (q[k] - cq) * (p[k] - cp).transpose();
    R = properRotation(H);
    t = cq - R * cp;
}

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    const auto mid = v.begin() + std::ptrdiff_t(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
}

/// Geman–McClure weight of a residual at scale σ.
double robustWeight(double r, double sigma) {
    if (!(sigma > 0.0)) return 1.0;
    const double s2 = sigma * sigma;
    return s2 / (s2 + r * r);
}

/// The rigid pose that the anchors agree on: least median of squared residuals over the
/// Procrustes fits of local anchor sets (each anchor with its nearest quarter), then
/// reweighted Procrustes from the best.
void anchorPose(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q, Eigen::Matrix3d& R,
                Eigen::Vector3d& t) {
    const std::size_t n = p.size();
    const std::size_t local = std::max<std::size_t>(3, n / 4);
    double best = std::numeric_limits<double>::infinity();
    R.setIdentity();
    t.setZero();
    std::vector<double> r2(n);
    const auto residuals = [&](const Eigen::Matrix3d& Rc, const Eigen::Vector3d& tc) {
        for (std::size_t k = 0; k < n; ++k) r2[k] = (Rc * p[k] + tc - q[k]).squaredNorm();
    };
    for (std::size_t a = 0; a < n; ++a) {
        std::vector<std::pair<double, std::size_t>> byDistance;
        for (std::size_t k = 0; k < n; ++k) byDistance.emplace_back((p[k] - p[a]).squaredNorm(), k);
        std::partial_sort(byDistance.begin(), byDistance.begin() + std::ptrdiff_t(std::min(local, n)), byDistance.end());
        std::vector<Eigen::Vector3d> ps, qs;
        for (std::size_t k = 0; k < std::min(local, n); ++k) ps.push_back(p[byDistance[k].second]), qs.push_back(q[byDistance[k].second]);
        Eigen::Matrix3d Rc;
        Eigen::Vector3d tc;
        weightedKabsch(ps, qs, std::vector<double>(ps.size(), 1.0), Rc, tc);
        residuals(Rc, tc);
        const double m = median(r2);
        if (m < best) best = m, R = Rc, t = tc;
    }
    for (int round = 0; round < 10; ++round) {
        residuals(R, t);
        const double sigma = std::sqrt(median(r2));
        std::vector<double> w(n);
        for (std::size_t k = 0; k < n; ++k) w[k] = robustWeight(std::sqrt(r2[k]), sigma);
        weightedKabsch(p, q, w, R, t);
    }
}

/// One start of the alignment and its state.
struct Alignment {
    std::string name;
    Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    int seed = -1;             ///< the anchor set (a seed's sparse map) that constrains it; −1: none
    Eigen::MatrixXd coef;      ///< Φᵀ M (posed source positions), K×3
    Eigen::MatrixXd posed;     ///< posed source positions, n×3
    Eigen::MatrixXd tau;       ///< displacement coefficients, K×3
    Eigen::MatrixXd C;         ///< functional map, K×K (source coefficients → target's)
    bool hasC = false;
    double energy = 0.0;
    double bending = 0.0;      ///< √(μ τᵀΛτ): the displacement's Dirichlet energy as a length
    std::vector<int> forward;  ///< last source → target correspondences
    std::vector<int> backward; ///< and target → source
};

class Aligner {
public:
    /// `targets`: the target's rows of every round, made for the schedule the alignment runs.
    Aligner(const Shape& s, const Shape& t, const std::vector<std::vector<std::pair<int, int>>>& anchors,
            const RefineOptions& o, const TargetSide& targets, bool alone = false)
        : S_(s), T_(t), anchorSets_(anchors), o_(o), targets_(targets), alone_(alone) {
        K_ = maxShell(s, t);
    }

    static int maxShell(const Shape& s, const Shape& t) { return int(std::min(s.phi.cols(), t.phi.cols())); }

    void start(Alignment& a) const {
        a.posed = (S_.X * a.R.transpose()).rowwise() + a.t.transpose();
        a.coef = S_.phi.transpose() * (S_.mass.asDiagonal() * a.posed);
        a.tau = Eigen::MatrixXd::Zero(K_, 3);
        a.C = Eigen::MatrixXd::Zero(K_, K_);
        a.hasC = false;
    }

    /// One correspondence/fit round at shell k (detail: the meshes themselves, not shells).
    void round(Alignment& a, int k, bool detail) const {
        const Eigen::Index n = S_.X.rows(), m = T_.X.rows();
        const auto Pk = S_.phi.leftCols(k);
        const auto Qk = T_.phi.leftCols(k);
        const Eigen::MatrixXd base = detail ? a.posed : Eigen::MatrixXd(Pk * a.coef.topRows(k));
        const Eigen::MatrixXd* positions = nullptr;
        const RowTree& targetTree = targets_.tree(k, detail, !a.hasC, &positions);
        const Eigen::MatrixXd& target = *positions;
        const Eigen::MatrixXd P = base + Pk * a.tau.topRows(k);
        const RowMatrix Ns = vertexNormals(S_.dec.mesh, P);
        const int s = a.hasC ? std::min<int>(o_.spectral_dimensions, k - 1) : 0;
        RowMatrix fs(n, 6 + s);
        fs.leftCols(3) = P;
        fs.middleCols(3, 3) = o_.normal_weight * Ns;
        if (s > 0) fs.rightCols(s) = o_.spectral_weight * (Pk * a.C.block(1, 0, s, k).transpose());
        const RowTree sourceTree(std::move(fs));
        std::vector<int> fwd, bwd;
        std::vector<double> df, db;
        // The last round's matches as hints (the same matches, found sooner).
        tbb::parallel_invoke([&] { targetTree.nearest(sourceTree.rows(), fwd, df, a.forward); },
                             [&] { sourceTree.nearest(targetTree.rows(), bwd, db, a.backward); });
        double energy = 0.0;
        for (Eigen::Index i = 0; i < n; ++i) energy += 0.5 * S_.mass(i) * df[std::size_t(i)];
        for (Eigen::Index j = 0; j < m; ++j) energy += 0.5 * T_.mass(j) * db[std::size_t(j)];
        a.energy = energy;
        a.forward = fwd;
        a.backward = bwd;

        std::vector<double> all(df);
        all.insert(all.end(), db.begin(), db.end());
        const double sigma = median(all);
        // Accumulated per source vertex: total weight ω_i, weighted target points and the
        // weighted target spectral rows, so that the fits are products with Φ.
        Eigen::VectorXd omega = Eigen::VectorXd::Zero(n);
        Eigen::MatrixXd goal = Eigen::MatrixXd::Zero(n, 3), spectral = Eigen::MatrixXd::Zero(n, k);
        const auto add = [&](Eigen::Index i, Eigen::Index j, double w) {
            omega(i) += w;
            goal.row(i) += w * target.row(j);
            spectral.row(i) += w * Qk.row(j);
        };
        for (Eigen::Index i = 0; i < n; ++i) add(i, fwd[std::size_t(i)], S_.mass(i) * robustWeight(df[std::size_t(i)], sigma));
        for (Eigen::Index j = 0; j < m; ++j) add(bwd[std::size_t(j)], j, T_.mass(j) * robustWeight(db[std::size_t(j)], sigma));
        if (a.seed >= 0 && !anchorSets_[std::size_t(a.seed)].empty()) {
            const auto& anchors = anchorSets_[std::size_t(a.seed)];
            const double alpha = o_.anchor_weight * (o_.landmarks ? 1.0 : std::pow(double(o_.first_shell) / double(k), o_.anchor_fade));
            std::vector<double> r(anchors.size());
            for (std::size_t q = 0; q < anchors.size(); ++q)
                r[q] = (P.row(anchors[q].first) - target.row(anchors[q].second)).norm();
            const double sa = median(r);
            for (std::size_t q = 0; q < anchors.size(); ++q)
                add(anchors[q].first, anchors[q].second, alpha / double(anchors.size()) * robustWeight(r[q], sa));
        }
        // C and τ do not depend on each other. Where one alignment runs alone (the other
        // direction) they are fitted side by side; where several do, that only adds overhead.
        // The same products either way.
        Eigen::MatrixXd C;
        Eigen::MatrixXd tau;
        const auto fitC = [&] {
            // C: orthogonal Procrustes, maximising Σ w ψ_jᵀ C φ_i.
            const Eigen::MatrixXd H = spectral.transpose() * Pk; // k×k
            Eigen::BDCSVD<Eigen::MatrixXd> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
            C = svd.matrixU() * svd.matrixV().transpose();
        };
        const auto fitTau = [&] {
            // τ: least squares of Σ ω_i |base_i + φ_i τ − goal_i/ω_i|² + μ τᵀΛτ.
            // G is symmetric: its lower triangle alone, by a rank-n update (half the
            // products), which is all the LDLᵀ factorisation reads.
            const Eigen::MatrixXd B = omega.cwiseSqrt().asDiagonal() * Pk;
            Eigen::MatrixXd G = Eigen::MatrixXd::Zero(k, k);
            G.selfadjointView<Eigen::Lower>().rankUpdate(B.transpose());
            G.diagonal() += o_.smoothness * S_.lambda.head(k).cwiseMax(0.0);
            G.diagonal().array() += 1e-12;
            Eigen::MatrixXd rhs = Pk.transpose() * (goal - omega.asDiagonal() * base);
            if (o_.arap) rhs += o_.smoothness * (Pk.transpose() * arapTerm(base, P));
            tau = G.ldlt().solve(rhs); // Eigen's LDLT reads the lower triangle
        };
        if (alone_)
            tbb::parallel_invoke(fitC, fitTau);
        else {
            fitC();
            fitTau();
        }
        a.C.setZero();
        a.C.topLeftCorner(k, k) = C;
        a.hasC = true;
        a.tau.setZero();
        a.tau.topRows(k) = tau;
        const Eigen::ArrayXd lambda = S_.lambda.head(k).cwiseMax(0.0).array();
        a.bending = std::sqrt(o_.smoothness * (a.tau.topRows(k).array().square().colwise() * lambda).sum());
    }

    /// Every shell in turn, `iterations` rounds each.
    void run(Alignment& a, const std::vector<int>& shells) const {
        for (int k : shells)
            for (int it = 0; it < o_.iterations; ++it) {
                throwIfCancelled(o_.cancel);
                round(a, k, false);
            }
    }

private:
    /// b − L B of as-rigid-as-possible deformation (Sorkine & Alexa 2007) with rest shape B
    /// and the rotations R_i that best carry B's edges at each vertex onto P's: with P = B + Φτ
    /// the ARAP energy is τᵀΛτ − 2 τᵀΦᵀ(b − L B) + const, so only this term is added to the
    /// Dirichlet energy's normal equations (R_i = I gives 0).
    Eigen::MatrixXd arapTerm(const Eigen::MatrixXd& B, const Eigen::MatrixXd& P) const {
        const Eigen::SparseMatrix<double>& L = S_.L;
        const Eigen::Index n = B.rows();
        const std::vector<Eigen::Matrix3d> R = rotations(B, P);
        Eigen::MatrixXd out(n, 3);
        tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const auto& r) {
            for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
                Eigen::Vector3d b = Eigen::Vector3d::Zero();
                for (Eigen::SparseMatrix<double>::InnerIterator it(L, i); it; ++it) {
                    const Eigen::Index j = it.row();
                    if (j == i) continue;
                    const Eigen::Vector3d e = (B.row(i) - B.row(j)).transpose();
                    b += -it.value() * (0.5 * (R[std::size_t(i)] + R[std::size_t(j)]) * e - e);
                }
                out.row(i) = b.transpose();
            }
        });
        return out;
    }

    /// At each vertex, the rotation that best carries B's edges onto P's (positive weights).
    std::vector<Eigen::Matrix3d> rotations(const Eigen::MatrixXd& B, const Eigen::MatrixXd& P) const {
        const Eigen::SparseMatrix<double>& L = S_.L;
        const Eigen::Index n = B.rows();
        std::vector<Eigen::Matrix3d> R(std::size_t(n), Eigen::Matrix3d::Identity());
        tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const auto& r) {
            for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
                Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
                for (Eigen::SparseMatrix<double>::InnerIterator it(L, i); it; ++it) {
                    const Eigen::Index j = it.row();
                    if (j == i || !(-it.value() > 0.0)) continue;
                    cov += -it.value() * (P.row(i) - P.row(j)).transpose() * (B.row(i) - B.row(j));
                }
                R[std::size_t(i)] = properRotation(cov);
            }
        });
        return R;
    }

    const Shape& S_;
    const Shape& T_;
    const std::vector<std::vector<std::pair<int, int>>>& anchorSets_; ///< in work-mesh vertices
    const RefineOptions& o_;
    const TargetSide& targets_;
    bool alone_ = false; ///< no other alignment runs beside this one
    int K_ = 0;
};

std::vector<int> shellSchedule(const RefineOptions& o, int maxShell) {
    std::vector<int> shells;
    const int last = std::min(o.last_shell, maxShell);
    double k = std::max(2, std::min(o.first_shell, last));
    for (;;) {
        const int ki = std::min(last, int(std::lround(k)));
        if (shells.empty() || ki > shells.back()) shells.push_back(ki);
        if (ki >= last) break;
        k *= std::max(1.01, o.shell_growth);
    }
    return shells;
}

/// `count` vertices of the shape's copy spread over it: farthest-point sampling by Euclidean
/// distance from vertex 0 (ties: the lower index).
std::vector<int> spreadVertices(const Shape& s, std::size_t count) {
    const Eigen::Index n = s.X.rows();
    std::vector<int> picked;
    Eigen::VectorXd d = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
    Eigen::Index next = 0;
    while (picked.size() < std::min<std::size_t>(count, std::size_t(n))) {
        picked.push_back(int(next));
        d = d.cwiseMin((s.X.rowwise() - s.X.row(next)).rowwise().squaredNorm());
        d.maxCoeff(&next);
    }
    return picked;
}

/// Anchor sets that need no seed, after Smooth Shells' spectral start: at low frequency the
/// Laplace–Beltrami eigenfunctions of two near-isometric shapes agree up to sign. For each of
/// the 2^m sign choices of the first m non-constant eigenfunctions (those of the null space
/// that several components add left out), `count` spread source vertices are paired with the
/// target vertices nearest to them in the embedding φ_i / √λ_i (input vertex ids). Fewer
/// than m such eigenfunctions on either shape: as many as both have.
struct SpectralStarts {
    std::vector<std::vector<std::pair<int, int>>> sets;
    std::vector<std::string> names; ///< "spectral +-+": the sign of each eigenfunction on the source
};

SpectralStarts spectralStarts(const Shape& S, const Shape& T, int m, std::size_t count) {
    const auto embedding = [m](const Shape& s) {
        std::vector<Eigen::Index> columns;
        const double top = s.lambda.maxCoeff();
        for (Eigen::Index c = 1; c < s.lambda.size() && int(columns.size()) < m; ++c)
            if (s.lambda(c) > 1e-8 * top) columns.push_back(c);
        Eigen::MatrixXd e(s.phi.rows(), Eigen::Index(columns.size()));
        for (std::size_t i = 0; i < columns.size(); ++i)
            e.col(Eigen::Index(i)) = s.phi.col(columns[i]) / std::sqrt(s.lambda(columns[i]));
        return e;
    };
    Eigen::MatrixXd es = embedding(S), et = embedding(T);
    const Eigen::Index d = std::min(es.cols(), et.cols());
    SpectralStarts out;
    if (d == 0) return out;
    es.conservativeResize(Eigen::NoChange, d);
    et.conservativeResize(Eigen::NoChange, d);
    const std::vector<int> from = spreadVertices(S, count);
    for (int signs = 0; signs < (1 << d); ++signs) {
        Eigen::RowVectorXd flip(d);
        std::string name = "spectral ";
        for (Eigen::Index i = 0; i < d; ++i) {
            flip(i) = signs & (1 << i) ? -1.0 : 1.0;
            name += flip(i) > 0 ? "+" : "-";
        }
        std::vector<std::pair<int, int>> set;
        for (int v : from) {
            Eigen::Index at = 0;
            (et.rowwise() - es.row(v).cwiseProduct(flip)).rowwise().squaredNorm().minCoeff(&at);
            set.emplace_back(S.dec.original[std::size_t(v)], T.dec.original[std::size_t(at)]);
        }
        out.sets.push_back(std::move(set));
        out.names.push_back(std::move(name));
    }
    return out;
}

/// The map on every input vertex of S: vertex v at P.row(v) takes the input vertex w of T
/// (at Y.row(w)) nearest in position and normal among those merged into the coarse image
/// image[representative of v] or into that image's neighbours on T's copy.
std::vector<int> denseToInputs(const Shape& S, const Shape& T, const Eigen::MatrixXd& P, const Eigen::MatrixXd& Y,
                               const std::vector<int>& image, double normalWeight) {
    const std::size_t n = S.full.vertices.size(), m = T.full.vertices.size();
    const RowMatrix Ns = vertexNormals(S.full, P), Nt = vertexNormals(T.full, Y);
    std::vector<std::vector<int>> members(std::size_t(T.X.rows()));
    for (std::size_t w = 0; w < m; ++w) members[std::size_t(T.dec.representative[w])].push_back(int(w));
    const VertexNeighbours around(T.dec.mesh);
    std::vector<int> dense(n, -1);
    const double wn2 = normalWeight * normalWeight;
    // On fine meshes the candidates are many (a 766K-vertex target: ~1300 for each of 550K
    // source vertices, 22 s), so they are searched through a k-d tree over the target's
    // [position, weighted normal]: of a source vertex's nearest rows, those in its region are
    // scored as below, and the region's best is among them unless none of them is in it (then
    // every candidate is scored).
    RowMatrix rows(Eigen::Index(m), 6);
    rows.leftCols(3) = Y;
    rows.rightCols(3) = normalWeight * Nt;
    const RowTree tree(std::move(rows));
    constexpr std::size_t kNearest = 16;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const auto& r) {
        std::array<std::size_t, kNearest> found;
        std::array<double, kNearest> squared;
        Eigen::Matrix<double, 1, 6> query;
        for (std::size_t v = r.begin(); v < r.end(); ++v) {
            const int coarse = image[std::size_t(S.dec.representative[v])];
            const auto region = around[std::size_t(coarse)];
            double best = std::numeric_limits<double>::infinity();
            int at = -1;
            const auto score = [&](int w) {
                const double d = (P.row(Eigen::Index(v)) - Y.row(w)).squaredNorm() +
                                 wn2 * (Ns.row(Eigen::Index(v)) - Nt.row(w)).squaredNorm();
                if (d < best || (d == best && w < at)) best = d, at = w;
            };
            query << P.row(Eigen::Index(v)), normalWeight * Ns.row(Eigen::Index(v));
            const std::size_t k = tree.nearest(query.data(), std::min(kNearest, m), found.data(), squared.data());
            for (std::size_t i = 0; i < k; ++i) {
                const int w = int(found[i]), c = T.dec.representative[std::size_t(w)];
                if (c == coarse || std::binary_search(region.begin(), region.end(), c)) score(w);
            }
            if (at < 0) {
                for (int w : members[std::size_t(coarse)]) score(w);
                for (int c : region)
                    for (int w : members[std::size_t(c)]) score(w);
            }
            dense[v] = at >= 0 ? at : T.dec.original[std::size_t(coarse)];
        }
    });
    return dense;
}

/// `a` from its pose through every shell of `targets`' schedule and the meshes themselves;
/// returns the schedule.
std::vector<int> alignThroughShells(const Shape& s, const Shape& t, const std::vector<std::vector<std::pair<int, int>>>& w,
                                    Alignment& a, const RefineOptions& o, const TargetSide& targets, bool alone = false) {
    const Aligner aligner(s, t, w, o, targets, alone);
    const std::vector<int>& shells = targets.shells();
    aligner.start(a);
    aligner.run(a, shells);
    for (int it = 0; it < o.iterations; ++it) aligner.round(a, shells.back(), true);
    return shells;
}

/// The other direction for every finalist: the target aligned to the source, seeded by that
/// finalist's map, once per entry of `fades` (in order), all side by side.
std::vector<std::vector<Alignment>> reverseAlignments(const Shape& S, const Shape& T, const std::vector<Alignment>& finalists,
                                                     const std::vector<std::vector<std::pair<int, int>>>& work,
                                                     const std::vector<double>& fades, const RefineOptions& options) {
    std::vector<std::vector<Alignment>> backs(finalists.size());
    // With landmarks each holds them (swapped) instead: one alignment, held to the end (fade 0).
    std::vector<std::vector<std::vector<std::pair<int, int>>>> seedsOfBack(finalists.size());
    const std::vector<int> spread = spreadVertices(S, std::size_t(std::max(3, options.reverse_anchors)));
    for (std::size_t f = 0; f < finalists.size(); ++f) {
        const Alignment& a = finalists[f];
        Alignment first;
        first.name = "reverse";
        first.seed = 0;
        seedsOfBack[f].resize(1);
        std::vector<Eigen::Vector3d> p, q;
        for (int v : spread) {
            if (!options.landmarks) seedsOfBack[f][0].emplace_back(a.forward[std::size_t(v)], v);
            p.push_back(T.X.row(a.forward[std::size_t(v)]).transpose());
            q.push_back(S.X.row(v).transpose());
        }
        anchorPose(p, q, first.R, first.t); // the pose from the finalist's map either way
        if (options.landmarks)
            for (const auto& [i, j] : work[0]) seedsOfBack[f][0].emplace_back(j, i);
        backs[f].assign(fades.size(), first);
    }
    const TargetSide sourceTargets(S, shellSchedule(options, Aligner::maxShell(T, S)), options);
    // Side by side (each on its own: the result does not depend on the thread count); one
    // alone fits C and τ side by side instead.
    const std::size_t jobs = finalists.size() * fades.size();
    tbb::parallel_for(std::size_t(0), jobs, [&](std::size_t job) {
        const std::size_t f = job / fades.size(), e = job % fades.size();
        RefineOptions o = options;
        o.anchor_fade = fades[e];
        alignThroughShells(T, S, seedsOfBack[f], backs[f][e], o, sourceTargets, jobs == 1);
    });
    return backs;
}

/// How clearly the fit chose: each finalist's map (its closer direction's) against the
/// winner's (map_distance), and the closest fit among those whose map lies elsewhere (the
/// rival, its margin, the uncertain flag). Returns the rival's finalist (finalists.size(): none).
std::size_t describeRival(const Shape& S, const Shape& T, const std::vector<Alignment>& finalists,
                          const std::vector<std::vector<Alignment>>& backs, const FinalistChoice& choice,
                          const std::vector<std::size_t>& order, Refinement& out) {
    const std::vector<std::size_t>& keptBack = choice.kept_reverse;
    const std::vector<double>& best = choice.fit;
    const double least = *std::min_element(best.begin(), best.end());
    const std::size_t chosen = choice.winner;
    std::size_t rivalIndex = finalists.size();
    const auto mapOf = [&](std::size_t f) -> const std::vector<int>& {
        const bool reverse = !backs[f].empty() && backs[f][keptBack[f]].energy < finalists[f].energy;
        return reverse ? backs[f][keptBack[f]].backward : finalists[f].forward;
    };
    const std::vector<int>& winner = mapOf(chosen);
    double rivalFit = 0.0;
    for (std::size_t f = 0; f < finalists.size(); ++f) {
        const std::vector<int>& map = mapOf(f);
        double d = 0.0;
        for (Eigen::Index i = 0; i < S.X.rows(); ++i)
            d += S.mass(i) * (T.X.row(map[std::size_t(i)]) - T.X.row(winner[std::size_t(i)])).norm();
        out.hypotheses[order[f]].map_distance = d;
        if (f != chosen && d > kRivalDistance && (out.rival.empty() || best[f] < rivalFit)) {
            out.rival = out.hypotheses[order[f]].name;
            rivalFit = best[f];
            rivalIndex = f;
            // A gap within a millionth is a tie, as in chooseFinalist().
            out.margin = best[f] - least <= 1e-6 ? 0.0 : (best[f] - least) / least;
        }
    }
    out.uncertain = !out.rival.empty() && out.margin < kUncertainMargin;
    return rivalIndex;
}

/// The map on every input vertex of S from an alignment through shell k: each takes the target
/// vertex nearest in position and normal among those merged into its coarse image or that
/// image's neighbours. Forward, the source moves (each input vertex with the coarse vertex it
/// was merged into); `reversed` (an alignment of T to S), the target.
std::vector<int> carryToEveryVertex(const Shape& S, const Shape& T, const Alignment& moved, bool reversed, int k,
                                    double normalWeight) {
    const auto posed = [&](const Shape& sh) {
        const Eigen::MatrixXd displacement = sh.phi.leftCols(k) * moved.tau.topRows(k);
        Eigen::MatrixXd P(Eigen::Index(sh.full.vertices.size()), 3);
        for (std::size_t v = 0; v < sh.full.vertices.size(); ++v)
            P.row(Eigen::Index(v)) = (moved.R * sh.full.vertices[v] + moved.t).transpose() + displacement.row(sh.dec.representative[v]);
        return P;
    };
    const auto still = [](const Shape& sh) {
        Eigen::MatrixXd P(Eigen::Index(sh.full.vertices.size()), 3);
        for (std::size_t v = 0; v < sh.full.vertices.size(); ++v) P.row(Eigen::Index(v)) = sh.full.vertices[v].transpose();
        return P;
    };
    return reversed ? denseToInputs(S, T, still(S), posed(T), moved.backward, normalWeight)
                    : denseToInputs(S, T, posed(S), still(T), moved.forward, normalWeight);
}

/// The starts: poses in the normalised frame that both copies share, one per anchor set with
/// three anchors or more on the small copies (named by `sets`' order: the seed, the families,
/// the spectral starts), then the principal-axis poses; only those of `only_starts` if given.
std::vector<Alignment> startPoses(const Shape& S, const Shape& Sc, const Shape& Tc, const Shape& T,
                                  const std::vector<const std::vector<std::pair<int, int>>*>& sets, std::size_t firstSpectral,
                                  const SpectralStarts& spectral, const std::vector<std::vector<std::pair<int, int>>>& workCoarse,
                                  const RefineOptions& options) {
    std::vector<Alignment> starts;
    for (std::size_t k = 0; k < sets.size(); ++k) {
        if (workCoarse[k].size() < 3) continue;
        Alignment a;
        a.name = options.landmarks     ? "landmarks"
                 : k == 0              ? "seed"
                 : k >= firstSpectral ? spectral.names[k - firstSpectral]
                                      : "family " + std::to_string(k + 1);
        a.seed = int(k);
        std::vector<Eigen::Vector3d> p, q;
        for (const auto& [i, j] : *sets[k]) p.push_back(S.full.vertices[std::size_t(i)]), q.push_back(T.full.vertices[std::size_t(j)]);
        anchorPose(p, q, a.R, a.t);
        starts.push_back(a);
    }
    // With landmarks the principal-axis poses are starts too, each holding the landmarks: a
    // few landmarks give a poor rigid pose between two poses of a body, and the closest fit
    // that keeps them is the map.
    if (options.seedless_starts || starts.empty()) {
        const Eigen::Vector3d cs = Sc.X.transpose() * Sc.mass, ct = Tc.X.transpose() * Tc.mass;
        const auto axes = [](const Shape& s, const Eigen::Vector3d& c) {
            const Eigen::MatrixXd d = s.X.rowwise() - c.transpose();
            Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(d.transpose() * s.mass.asDiagonal() * d);
            return Eigen::Matrix3d(es.eigenvectors());
        };
        const Eigen::Matrix3d Es = axes(Sc, cs), Et = axes(Tc, ct);
        const bool holdLandmarks = options.landmarks && !starts.empty();
        for (int flip = 0; flip < 4; ++flip) {
            Eigen::Vector3d d(flip & 1 ? -1.0 : 1.0, flip & 2 ? -1.0 : 1.0, 1.0);
            if ((Et * d.asDiagonal() * Es.transpose()).determinant() < 0) d(2) = -1.0;
            Alignment a;
            a.name = std::string("axes ") + (d(0) > 0 ? "+" : "-") + (d(1) > 0 ? "+" : "-") + (d(2) > 0 ? "+" : "-");
            a.R = Et * d.asDiagonal() * Es.transpose();
            a.t = ct - a.R * cs;
            if (holdLandmarks) a.seed = 0;
            starts.push_back(a);
        }
    }
    if (!options.only_starts.empty()) {
        std::vector<Alignment> kept;
        for (const auto& a : starts)
            if (std::find(options.only_starts.begin(), options.only_starts.end(), a.name) != options.only_starts.end())
                kept.push_back(a);
        if (kept.empty()) throw InputError("refine: none of the starts asked for exists");
        starts = std::move(kept);
    }
    return starts;
}

/// Anchors in range on both meshes, and at most 8 spectral sign choices (2^m starts).
void checkRefineInput(const Mesh& source, const Mesh& target, const std::vector<std::pair<int, int>>& anchors,
                      const RefineOptions& options, const std::vector<std::vector<std::pair<int, int>>>& alternatives) {
    const auto check = [&](const std::vector<std::pair<int, int>>& pairs) {
        for (const auto& [a, b] : pairs)
            if (a < 0 || b < 0 || std::size_t(a) >= source.vertices.size() || std::size_t(b) >= target.vertices.size())
                throw InputError("refine: an anchor vertex is out of range");
    };
    check(anchors);
    if (options.spectral_starts > 8)
        throw InputError("refine: spectral_starts " + std::to_string(options.spectral_starts) +
                         " is more than 8 (2^m starts)");
    for (const auto& alt : alternatives) check(alt);
}

/// The finalists: the starts by coarse energy and bending (ties: the earlier start), the first
/// `finalists` of them, then the seed's start if it is not among them: with the alternatives
/// there are more starts that come as close on the small copies, and a shape's symmetries tie
/// exactly.
std::vector<std::size_t> finalistOrder(const std::vector<Alignment>& starts, int finalists) {
    std::vector<std::size_t> order(starts.size());
    std::iota(order.begin(), order.end(), 0);
    const auto total = [](const Alignment& a) { return a.energy + a.bending; };
    std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return total(starts[x]) < total(starts[y]); });
    order.resize(std::min<std::size_t>(order.size(), std::size_t(std::max(1, finalists))));
    if (!starts.empty() && starts[0].seed == 0 && std::find(order.begin(), order.end(), 0) == order.end())
        order.push_back(0);
    return order;
}

} // namespace

Refinement refineMap(const Mesh& source, const Mesh& target, const std::vector<std::pair<int, int>>& anchors,
                     const RefineOptions& options, const std::vector<std::vector<std::pair<int, int>>>& alternatives) {
    const auto begin = Clock::now();
    checkRefineInput(source, target, anchors, options, alternatives);
    // The starts compete on small copies of the meshes, the finalists are aligned on the finer ones.
    Refinement out;
    auto lap = Clock::now();
    const auto stage = [&](const char* name) {
        const auto now = Clock::now();
        out.stage_seconds.emplace_back(name, std::chrono::duration<double>(now - lap).count());
        lap = now;
    };
    Shape S, T, Sc, Tc;
    const std::size_t fine = options.max_vertices, coarse = std::min(options.hypothesis_vertices, fine);
    // Most of this is the fine copies' eigen-solves, each on one thread: they start first (four
    // tasks handed out as they came took a third longer on two cores).
    // The small copies need the eigenpairs of the starts' shells only (up to hypothesis_shell).
    const int coarsePairs =
        options.hypothesis_shell > 0 ? std::min(options.last_shell, options.hypothesis_shell) : options.last_shell;
    tbb::parallel_invoke([&] { std::tie(S, Sc) = prepareShapes(source, fine, coarse, options.last_shell, coarsePairs, "source"); },
                         [&] { std::tie(T, Tc) = prepareShapes(target, fine, coarse, options.last_shell, coarsePairs, "target"); });
    // The anchor sets: the seed's (or the landmarks), then the alternatives', then the
    // spectral starts', on each copy (the spectral ones from the finer copies' eigenfunctions).
    std::vector<const std::vector<std::pair<int, int>>*> sets{&anchors};
    if (!options.landmarks && options.family_starts)
        for (const auto& alt : alternatives) sets.push_back(&alt);
    const std::size_t firstSpectral = sets.size();
    const SpectralStarts spectral = !options.landmarks && options.seedless_starts && options.spectral_starts > 0
                                        ? spectralStarts(S, T, options.spectral_starts, std::size_t(std::max(3, options.spectral_anchors)))
                                        : SpectralStarts{};
    for (const auto& set : spectral.sets) sets.push_back(&set);
    const auto workAnchors = [&](const Shape& a, const Shape& b) {
        std::vector<std::vector<std::pair<int, int>>> work;
        for (const auto* set : sets) {
            work.emplace_back();
            for (const auto& [i, j] : *set)
                work.back().emplace_back(a.dec.representative[std::size_t(i)], b.dec.representative[std::size_t(j)]);
        }
        return work;
    };
    const std::vector<std::vector<std::pair<int, int>>> work = workAnchors(S, T), workCoarse = workAnchors(Sc, Tc);
    stage("decimate and eigenpairs");
    out.source_vertices = std::size_t(S.X.rows());
    out.target_vertices = std::size_t(T.X.rows());

    std::vector<Alignment> starts = startPoses(S, Sc, Tc, T, sets, firstSpectral, spectral, workCoarse, options);
    // Each start through every shell and the meshes themselves; the lowest final energy wins.
    // The starts are independent: aligned side by side (each on its own, so the result does not
    // depend on the thread count), listed in their order.
    // The target's rows do not depend on the start: made once per pair of copies.
    // The starts stop at hypothesis_shell: their SVDs cost k³ whatever the copy's size, and
    // the last shells' were most of this stage.
    const int coarseShells = Aligner::maxShell(Sc, Tc);
    const TargetSide coarseTargets(
        Tc, shellSchedule(options, options.hypothesis_shell > 0 ? std::min(coarseShells, options.hypothesis_shell) : coarseShells),
        options);
    tbb::parallel_for(std::size_t(0), starts.size(),
                      [&](std::size_t k) { alignThroughShells(Sc, Tc, workCoarse, starts[k], options, coarseTargets); });
    out.hypothesis_shells = coarseTargets.shells();
    for (const auto& a : starts) {
        out.hypotheses.push_back({a.name, a.energy, -1.0, false});
        out.hypotheses.back().bending = a.bending;
    }
    stage("starts");
    const std::vector<std::size_t> order = finalistOrder(starts, options.finalists);
    // The finalists on the finer copies, each then also the other way (below); the closest fit
    // (lowest product-space energy) of any of them in either direction wins. (Each was also
    // aligned with the Dirichlet energy alone until 2026-12-21, for parts glued in the source
    // that hold ARAP back; the other direction, which deforms the target, does that now, and
    // no map of the dev data changed without it.)
    std::vector<Alignment> finalists(order.size());
    std::vector<std::vector<int>> schedules(finalists.size());
    const TargetSide fineTargets(T, shellSchedule(options, Aligner::maxShell(S, T)), options);
    tbb::parallel_for(std::size_t(0), finalists.size(), [&](std::size_t f) {
        finalists[f] = starts[order[f]];
        schedules[f] = alignThroughShells(S, T, work, finalists[f], options, fineTargets);
    });
    for (std::size_t f = 0; f < order.size(); ++f) {
        out.hypotheses[order[f]].fine_energy = finalists[f].energy;
        out.hypotheses[order[f]].fine_bending = finalists[f].bending;
    }
    out.deformation = options.arap ? "arap" : "dirichlet";
    stage("finalists");

    // The other direction, for every finalist: the target aligned to the source, seeded by that
    // finalist's map (its anchors at spread source vertices; one start each, so no new global
    // choice). The deformation is regularised on the shape it moves, and parts glued in that
    // shape hold it back, so the shape deformed matters. These anchors come from a refined map,
    // so besides fading like the seed's they may hold to the end: one alignment per entry of
    // reverse_fades, the closest fit kept (ties: the first).
    const std::vector<double> fades = options.landmarks              ? std::vector<double>{0.0}
                                      : options.reverse_fades.empty() ? std::vector<double>{options.anchor_fade}
                                                                      : options.reverse_fades;
    std::vector<std::vector<Alignment>> backs;
    if (options.both_directions) {
        backs = reverseAlignments(S, T, finalists, work, fades, options);
        stage("reverse");
    } else
        backs.resize(finalists.size());
    // Each finalist's closer direction (forward unless the reverse is strictly lower), and of
    // these the closest fit wins. Energies within a millionth of the unit-area shapes' size are
    // float noise (a shape and its copy fit to 1e-6 or less under each of its symmetries): such
    // ties go to the start listed first (the seed before the others).
    std::vector<double> forwardFits(finalists.size());
    std::vector<std::vector<double>> reverseFits(finalists.size());
    for (std::size_t f = 0; f < finalists.size(); ++f) {
        forwardFits[f] = finalists[f].energy;
        for (const auto& b : backs[f]) reverseFits[f].push_back(b.energy);
    }
    const FinalistChoice choice = chooseFinalist(forwardFits, reverseFits, order);
    const std::vector<std::size_t>& keptBack = choice.kept_reverse;
    for (std::size_t f = 0; f < finalists.size(); ++f)
        if (!backs[f].empty()) out.hypotheses[order[f]].reverse_energy = backs[f][keptBack[f]].energy;
    const std::size_t chosen = choice.winner;
    out.hypotheses[order[chosen]].won = true;
    const std::size_t rivalIndex = describeRival(S, T, finalists, backs, choice, order, out);
    out.shells = schedules[chosen];
    Alignment a = std::move(finalists[chosen]);
    out.energy = a.energy;
    Alignment back;
    bool reversed = false;
    if (!backs[chosen].empty()) {
        for (const auto& b : backs[chosen]) out.reverse_energies.push_back(b.energy);
        back = std::move(backs[chosen][keptBack[chosen]]);
        out.reverse_fade = fades[keptBack[chosen]];
        out.reverse_energy = back.energy;
        out.reverse_bending = back.bending;
        reversed = choice.reversed; // the reverse strictly closer than the forward fit
    }
    out.direction = reversed ? "reverse" : "forward";
    if (reversed) out.energy = back.energy;

    // Every input vertex of the source, by the winner's map; when the choice is uncertain, by the
    // rival's too, carried the same way, for the user to compare.
    const int K = out.shells.back(); // both directions ran the same schedule
    out.dense = reversed ? carryToEveryVertex(S, T, back, true, K, options.normal_weight)
                         : carryToEveryVertex(S, T, a, false, K, options.normal_weight);
    if (out.uncertain && rivalIndex < finalists.size()) {
        const Alignment& ra = finalists[rivalIndex];
        const bool rivalReversed = !backs[rivalIndex].empty() && backs[rivalIndex][keptBack[rivalIndex]].energy < ra.energy;
        out.rival_dense = carryToEveryVertex(S, T, rivalReversed ? backs[rivalIndex][keptBack[rivalIndex]] : ra, rivalReversed,
                                             schedules[rivalIndex].back(), options.normal_weight);
    }
    stage("every vertex");
    out.seconds = std::chrono::duration<double>(Clock::now() - begin).count();
    return out;
}

} // namespace topomatch
