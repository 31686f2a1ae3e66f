// Minimum-cost assignment by shortest augmenting paths with potentials.
#include "topomatch/assignment.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace topomatch {

Assignment solveAssignment(const Eigen::MatrixXd& cost) {
    const int n = int(cost.rows()), m = int(cost.cols());
    if (n > m) throw std::invalid_argument("solveAssignment: more rows than columns");
    if (!cost.allFinite()) throw std::invalid_argument("solveAssignment: non-finite cost");
    Assignment out;
    out.column.assign(n, -1);
    if (n == 0) return out;

    // 1-based internals: column 0 is the virtual start of each augmenting path.
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<double> u(n + 1, 0.0), v(m + 1, 0.0); // row and column potentials
    std::vector<int> rowOf(m + 1, 0);                  // row matched to each column (0 = free)
    std::vector<int> prev(m + 1, 0);                   // previous column on the shortest path
    std::vector<double> dist(m + 1);
    std::vector<char> done(m + 1);
    for (int i = 1; i <= n; ++i) {
        // Dijkstra over columns with reduced costs c(r, j) - u[r] - v[j] >= 0, from row i.
        rowOf[0] = i;
        int j0 = 0;
        std::fill(dist.begin(), dist.end(), inf);
        std::fill(done.begin(), done.end(), 0);
        do {
            done[j0] = 1;
            const int r = rowOf[j0];
            double best = inf;
            int j1 = 0;
            for (int j = 1; j <= m; ++j) {
                if (done[j]) continue;
                const double reduced = cost(r - 1, j - 1) - u[r] - v[j];
                if (reduced < dist[j]) dist[j] = reduced, prev[j] = j0;
                if (dist[j] < best) best = dist[j], j1 = j;
            }
            // Shift the potentials so that the tree's reduced costs stay 0 and the rest >= 0.
            for (int j = 0; j <= m; ++j) {
                if (done[j]) u[rowOf[j]] += best, v[j] -= best;
                else dist[j] -= best;
            }
            j0 = j1;
        } while (rowOf[j0] != 0);
        // Augment along the path back to the start.
        do {
            const int j1 = prev[j0];
            rowOf[j0] = rowOf[j1];
            j0 = j1;
        } while (j0 != 0);
    }
    for (int j = 1; j <= m; ++j)
        if (rowOf[j] != 0) out.column[rowOf[j] - 1] = j - 1;
    for (int i = 0; i < n; ++i) out.cost += cost(i, out.column[i]);
    return out;
}

} // namespace topomatch
