// Biharmonic distances from the cotangent Laplacian's low eigenpairs (Spectra, shift-invert).
#include "topomatch/biharmonic.h"

#include <Eigen/SparseCholesky>
#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace topomatch {

Eigen::SparseMatrix<double> cotanLaplacian(const Mesh& mesh) {
    const Eigen::Index n = Eigen::Index(mesh.vertices.size());
    std::vector<Eigen::Triplet<double>> entries;
    entries.reserve(mesh.faces.size() * 12);
    for (const auto& t : mesh.faces) {
        for (int k = 0; k < 3; ++k) {
            // The angle at corner k faces the edge (i, j).
            const int c = t[k], i = t[(k + 1) % 3], j = t[(k + 2) % 3];
            const Eigen::Vector3d a = mesh.vertices[i] - mesh.vertices[c], b = mesh.vertices[j] - mesh.vertices[c];
            const double sine = a.cross(b).norm();
            if (sine <= 1e-300) continue; // a degenerate face adds nothing
            const double w = 0.5 * a.dot(b) / sine;
            entries.emplace_back(i, j, -w);
            entries.emplace_back(j, i, -w);
            entries.emplace_back(i, i, w);
            entries.emplace_back(j, j, w);
        }
    }
    Eigen::SparseMatrix<double> L(n, n);
    L.setFromTriplets(entries.begin(), entries.end());
    return L;
}

Eigen::VectorXd lumpedMass(const Mesh& mesh) {
    Eigen::VectorXd m = Eigen::VectorXd::Zero(Eigen::Index(mesh.vertices.size()));
    for (const auto& t : mesh.faces) {
        const double area =
            0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
        for (int v : t) m(v) += area / 3.0;
    }
    return m;
}

namespace {
/// y = (L − σM)⁻¹ x for Spectra's shift-invert mode, by a sparse LDLᵀ factorisation.
class ShiftInvert {
public:
    using Scalar = double;
    ShiftInvert(const Eigen::SparseMatrix<double>& L, const Eigen::SparseMatrix<double>& M) : L_(L), M_(M) {}
    Eigen::Index rows() const { return L_.rows(); }
    Eigen::Index cols() const { return L_.cols(); }
    void set_shift(double sigma) {
        solver_.compute(L_ - sigma * M_);
        if (solver_.info() != Eigen::Success) throw std::runtime_error("biharmonic: the Laplacian factorisation failed");
    }
    void perform_op(const double* x, double* y) const {
        Eigen::Map<Eigen::VectorXd>(y, rows()) = solver_.solve(Eigen::Map<const Eigen::VectorXd>(x, rows()));
    }

private:
    const Eigen::SparseMatrix<double>& L_;
    const Eigen::SparseMatrix<double>& M_;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver_;
};
} // namespace

namespace {

/// The eigenpairs of L φ = λ M φ for a positive diagonal M (`mass`), the constant first.
LaplaceEigenpairs solveEigenpairs(const Eigen::SparseMatrix<double>& L, const Eigen::VectorXd& mass, int eigenpairs,
                                  double tolerance) {
    const Eigen::Index n = L.rows();
    Eigen::SparseMatrix<double> M(n, n);
    M.reserve(Eigen::VectorXi::Constant(n, 1));
    for (Eigen::Index v = 0; v < n; ++v) M.insert(v, v) = mass(v);

    // Lanczos can converge to a later eigenvalue before the last copy of a repeated one (seen
    // on a sphere: four of the five l = 2 pairs, then l = 3); computing a few more than needed
    // and keeping the smallest gives the wanted ones.
    const Eigen::Index want = std::min<Eigen::Index>(eigenpairs + 1, n - 2);
    const Eigen::Index nev = std::min<Eigen::Index>(want + 10, n - 2);
    const Eigen::Index ncv = std::min<Eigen::Index>(n, std::max<Eigen::Index>(2 * nev + 1, nev + 20));
    // σ slightly below 0: L − σM is positive definite, and the eigenvalues nearest σ are the
    // smallest, the constant vector's 0 first. The scale is the mean diagonal ratio.
    const double sigma = -1e-6 * (L.diagonal().array() / mass.array()).mean();
    ShiftInvert op(L, M);
    Spectra::SparseSymMatProd<double> bop(M);
    Spectra::SymGEigsShiftSolver<ShiftInvert, Spectra::SparseSymMatProd<double>, Spectra::GEigsMode::ShiftInvert> eigs(
        op, bop, nev, ncv, sigma);
    eigs.init();
    eigs.compute(Spectra::SortRule::LargestMagn, 1000, tolerance, Spectra::SortRule::SmallestAlge);
    if (eigs.info() != Spectra::CompInfo::Successful)
        throw std::runtime_error("biharmonic: the eigen-solver did not converge");
    const Eigen::VectorXd values = eigs.eigenvalues();
    const Eigen::MatrixXd vectors = eigs.eigenvectors();
    // Ascending; drop the constant (smallest) pair.
    const Eigen::Index K = std::min<Eigen::Index>(values.size(), want) - 1;
    LaplaceEigenpairs out;
    out.values = values.segment(1, K);
    out.vectors = vectors.middleCols(1, K);
    out.area = mass.sum();
    return out;
}

} // namespace

LaplaceEigenpairs laplaceEigenpairs(const Mesh& mesh, int eigenpairs, double tolerance) {
    const Eigen::Index n = Eigen::Index(mesh.vertices.size());
    if (n < 4) throw std::invalid_argument("biharmonic: the mesh has fewer than 4 vertices");
    if (eigenpairs < 1) throw std::invalid_argument("biharmonic: eigenpairs must be positive");
    const Eigen::SparseMatrix<double> L = cotanLaplacian(mesh);
    Eigen::VectorXd mass = lumpedMass(mesh);
    const double floor = 1e-12 * std::max(mass.maxCoeff(), 1e-300);
    // A vertex all of whose faces have (next to) no area has no mass and no cotangent weight:
    // L φ = λ M φ does not determine its value (each such vertex is a null vector of its own).
    // The problem is solved on the other vertices, and each of these takes the mean of its
    // edge neighbours' values, nearest ones first.
    std::vector<Eigen::Index> kept, index(std::size_t(n), -1);
    for (Eigen::Index v = 0; v < n; ++v)
        if (mass(v) > floor) index[std::size_t(v)] = Eigen::Index(kept.size()), kept.push_back(v);
    LaplaceEigenpairs out;
    if (Eigen::Index(kept.size()) == n || kept.size() < 4) {
        // Vertices in no face (or a mesh of hardly any area) get a tiny mass so that M stays
        // positive definite.
        for (Eigen::Index v = 0; v < n; ++v) mass(v) = std::max(mass(v), floor);
        out = solveEigenpairs(L, mass, eigenpairs, tolerance);
    } else {
        const Eigen::Index r = Eigen::Index(kept.size());
        std::vector<Eigen::Triplet<double>> entries;
        Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(r), reducedMass(r);
        for (Eigen::Index k = 0; k < L.outerSize(); ++k)
            for (Eigen::SparseMatrix<double>::InnerIterator it(L, k); it; ++it) {
                const Eigen::Index i = index[std::size_t(it.row())], j = index[std::size_t(it.col())];
                if (i < 0 || j < 0 || i == j) continue;
                entries.emplace_back(i, j, it.value());
                diagonal(i) -= it.value(); // rows sum to zero without the dropped vertices
            }
        for (Eigen::Index i = 0; i < r; ++i) entries.emplace_back(i, i, diagonal(i)), reducedMass(i) = mass(kept[std::size_t(i)]);
        Eigen::SparseMatrix<double> Lr(r, r);
        Lr.setFromTriplets(entries.begin(), entries.end());
        const LaplaceEigenpairs reduced = solveEigenpairs(Lr, reducedMass, std::min<int>(eigenpairs, int(r) - 3), tolerance);
        out.values = reduced.values;
        out.area = mass.sum();
        out.vectors = Eigen::MatrixXd::Zero(n, reduced.vectors.cols());
        for (Eigen::Index i = 0; i < r; ++i) out.vectors.row(kept[std::size_t(i)]) = reduced.vectors.row(i);
        // The dropped vertices, breadth first from the kept ones along the faces' edges: each
        // takes the mean of its neighbours nearer the kept ones; one no kept vertex reaches keeps 0.
        const VertexNeighbours around(mesh);
        std::vector<char> known(std::size_t(n), 0);
        for (Eigen::Index v : kept) known[std::size_t(v)] = 1;
        const BreadthFirst order = breadthFirst(around, known);
        for (int v : order.reached) {
            int count = 0;
            Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero(out.vectors.cols());
            for (int w : around[std::size_t(v)])
                if (order.depth[std::size_t(w)] >= 0 && order.depth[std::size_t(w)] < order.depth[std::size_t(v)])
                    sum += out.vectors.row(w), ++count;
            out.vectors.row(v) = sum / double(count);
        }
    }
    for (Eigen::Index k = 0; k < out.vectors.cols(); ++k) {
        Eigen::Index at = 0;
        out.vectors.col(k).cwiseAbs().maxCoeff(&at);
        if (out.vectors(at, k) < 0) out.vectors.col(k) = -out.vectors.col(k); // a fixed sign, for reproducible results
    }
    return out;
}

BiharmonicDistance::BiharmonicDistance(const Mesh& mesh, int eigenpairs) {
    const LaplaceEigenpairs e = laplaceEigenpairs(mesh, eigenpairs);
    lambda_ = e.values;
    embedding_ = e.vectors * e.values.cwiseInverse().asDiagonal();
}

double BiharmonicDistance::distance(int x, int y) const {
    if (x < 0 || y < 0 || x >= embedding_.rows() || y >= embedding_.rows())
        throw std::out_of_range("biharmonic: vertex out of range");
    return (embedding_.row(x) - embedding_.row(y)).norm();
}

SampleDistances BiharmonicDistance::sampleDistances(const std::vector<int>& samples) const {
    const Eigen::Index m = Eigen::Index(samples.size()), n = embedding_.rows();
    Eigen::MatrixXd S(m, embedding_.cols());
    for (Eigen::Index k = 0; k < m; ++k) {
        if (samples[std::size_t(k)] < 0 || samples[std::size_t(k)] >= n)
            throw std::out_of_range("biharmonic: sample out of range");
        S.row(k) = embedding_.row(samples[std::size_t(k)]);
    }
    // |a − b|² = |a|² + |b|² − 2 a·b, as one matrix product.
    const Eigen::VectorXd sn = S.rowwise().squaredNorm(), vn = embedding_.rowwise().squaredNorm();
    Eigen::MatrixXd d2 = -2.0 * S * embedding_.transpose();
    d2.colwise() += sn;
    d2.rowwise() += vn.transpose();
    SampleDistances out;
    out.rows = d2.cwiseMax(0.0).cwiseSqrt().cast<float>();
    out.between.resize(m, m);
    for (Eigen::Index k = 0; k < m; ++k)
        for (Eigen::Index l = 0; l < m; ++l) out.between(k, l) = k == l ? 0.0 : distance(samples[std::size_t(k)], samples[std::size_t(l)]);
    return out;
}

} // namespace topomatch
