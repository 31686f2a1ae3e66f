// topomatch/biharmonic.h — biharmonic distances (Lipman, Rustamov & Funkhouser 2010; design §4).
//
// d_B(x, y)² = Σ_{k=1..K} (φ_k(x) − φ_k(y))² / λ_k², where L φ = λ M φ for the cotangent
// Laplacian L and the lumped (barycentric) mass matrix M, and the φ_k are the first K
// non-constant eigenvectors, M-orthonormal. The eigenpairs come from Spectra's Lanczos
// solver in shift-invert mode around 0, with a sparse Cholesky factorisation of L + εM
// (Eigen's SimplicialLDLT). The constructor does that work once; distances are then a
// K-dimensional Euclidean distance between rows of the embedding.
//
//   topomatch::BiharmonicDistance b(mesh, 100);
//   double d = b.distance(3, 17);
//   topomatch::SampleDistances s = b.sampleDistances(samples);   // as GeodesicSolver's
#pragma once

#include "topomatch/geodesic.h"
#include "topomatch/mesh.h"

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <vector>

namespace topomatch {

/// The cotangent Laplacian (positive semi-definite: L_ij = −(cot α + cot β)/2 on edges, rows
/// summing to zero) and the lumped mass (a third of the area of the faces at each vertex).
Eigen::SparseMatrix<double> cotanLaplacian(const Mesh& mesh);
Eigen::VectorXd lumpedMass(const Mesh& mesh);

/// The first K non-constant eigenpairs of L φ = λ M φ (ascending; φ M-orthonormal, each with
/// its largest entry positive), and the total area. Vertices all of whose faces have no area
/// (no mass, no cotangent weight: the problem says nothing of them) are left out of it and take
/// the mean of their edge neighbours' values.
struct LaplaceEigenpairs {
    Eigen::VectorXd values;
    Eigen::MatrixXd vectors; ///< one column per eigenpair
    double area = 0.0;
};
/// `tolerance`: the Lanczos solver's relative accuracy of each eigenvalue.
LaplaceEigenpairs laplaceEigenpairs(const Mesh& mesh, int eigenpairs, double tolerance = 1e-10);

class BiharmonicDistance {
public:
    /// Computes the first `eigenpairs` non-constant eigenpairs (fewer on tiny meshes).
    /// Throws std::runtime_error if the eigen-solver does not converge.
    BiharmonicDistance(const Mesh& mesh, int eigenpairs);

    double distance(int x, int y) const;
    SampleDistances sampleDistances(const std::vector<int>& samples) const;

    const Eigen::VectorXd& eigenvalues() const { return lambda_; } ///< ascending, non-zero
    /// Row v: vertex v's coordinates φ_k(v)/λ_k, k = 1..K.
    const Eigen::MatrixXd& embedding() const { return embedding_; }

private:
    Eigen::VectorXd lambda_;
    Eigen::MatrixXd embedding_;
};

} // namespace topomatch
