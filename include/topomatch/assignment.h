// topomatch/assignment.h — minimum-cost bipartite matching (the EM matcher's M-step, design §4).
//
// solveAssignment() takes a dense n×m cost matrix (n ≤ m) and assigns every row a distinct
// column so that the total cost is minimal: shortest augmenting paths with dual potentials
// (the Hungarian method in Jonker–Volgenant form), O(n²m), exact for any finite costs and
// deterministic (equal path lengths are broken by column order). To maximise a likelihood P,
// pass −P or −log P. (The rest of the matching module, issue 3, builds on it.)
//
//   Eigen::MatrixXd cost = ...;                     // rows: source samples, cols: target samples
//   topomatch::Assignment a = topomatch::solveAssignment(cost);
//   int j = a.column[i];                            // the target of source i
#pragma once

#include <Eigen/Core>

#include <vector>

namespace topomatch {

struct Assignment {
    std::vector<int> column;   ///< column of each row
    double cost = 0.0;         ///< Σ cost(i, column[i])
};

/// Minimum-cost assignment of the rows of `cost` (n ≤ m, finite entries) to distinct columns.
/// Throws std::invalid_argument for n > m or non-finite costs.
Assignment solveAssignment(const Eigen::MatrixXd& cost);

} // namespace topomatch
