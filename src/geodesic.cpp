// Fast marching on triangle meshes with planar unfolding, and edge Dijkstra for comparison.
#include "topomatch/geodesic.h"

#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>

namespace topomatch {

GeodesicSolver::GeodesicSolver(const Mesh& mesh, Method method)
    : mesh_(mesh), method_(method), adjacency_(mesh) {
    double total = 0.0;
    for (const auto& t : mesh_.faces)
        for (int k = 0; k < 3; ++k) total += (mesh_.vertices[t[k]] - mesh_.vertices[t[(k + 1) % 3]]).norm();
    slack_ = mesh_.faces.empty() ? 0.0 : 2.0 * total / double(3 * mesh_.faces.size());
}

std::vector<double> GeodesicSolver::distances(const std::vector<int>& sources) const {
    std::vector<double> d(mesh_.vertices.size(), std::numeric_limits<double>::infinity());
    march(d, sources, false);
    return d;
}

void GeodesicSolver::update(std::vector<double>& d, int source) const {
    if (d.size() != mesh_.vertices.size()) throw std::invalid_argument("GeodesicSolver::update: wrong size");
    march(d, {source}, true);
}

double GeodesicSolver::triangleUpdate(int c, int a, int b, const std::vector<double>& d) const {
    // Unfold triangle (a, b, c) with a at the origin and b on the +x axis; c above the axis.
    const Eigen::Vector3d& A = mesh_.vertices[a];
    const Eigen::Vector3d& B = mesh_.vertices[b];
    const Eigen::Vector3d& C = mesh_.vertices[c];
    const double lc = (B - A).norm(), lb = (C - A).norm(), la = (C - B).norm();
    const double da = d[a], db = d[b];
    const double edge = std::min(da + lb, db + la);
    if (lc <= 0.0) return edge;
    const double cx = (lb * lb - la * la + lc * lc) / (2.0 * lc);
    const double cy = std::sqrt(std::max(0.0, lb * lb - cx * cx));
    // The virtual source: at distance da from a and db from b, below the axis.
    const double sx = (da * da - db * db + lc * lc) / (2.0 * lc);
    const double sy2 = da * da - sx * sx;
    if (sy2 < 0.0 || cy <= 0.0) return edge; // the two distances are not a point source's
    const double sy = -std::sqrt(sy2);
    // The straight line from the source to c must cross the edge ab inside the segment.
    const double x0 = sx + (cx - sx) * (-sy) / (cy - sy);
    if (x0 < 0.0 || x0 > lc) return edge;
    return std::min(edge, std::hypot(cx - sx, cy - sy));
}

void GeodesicSolver::march(std::vector<double>& d, const std::vector<int>& sources, bool prune) const {
    const int n = int(mesh_.vertices.size());
    using Item = std::pair<double, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
    // Accepted vertices of this march; with pruning, vertices keep older (smaller) distances
    // and count as accepted for the triangle updates only once this march reaches them.
    std::vector<char> accepted(n, 0);
    std::vector<double> mine(prune ? n : 0, std::numeric_limits<double>::infinity());
    auto& cur = prune ? mine : d;
    for (int s : sources) {
        if (s < 0 || s >= n) throw std::out_of_range("GeodesicSolver: source vertex out of range");
        cur[s] = 0.0;
        heap.emplace(0.0, s);
    }
    while (!heap.empty()) {
        const auto [dv, v] = heap.top();
        heap.pop();
        if (accepted[v] || dv > cur[v]) continue;
        accepted[v] = 1;
        if (prune) {
            // Stop where an earlier source is closer by more than a band of a few edges: inside
            // the band this march still feeds the updates of the vertices just past the
            // boundary between the two sources' regions.
            if (dv >= d[v] + slack_) continue;
            d[v] = std::min(d[v], dv);
        }
        for (int k = adjacency_.start[v]; k < adjacency_.start[v + 1]; ++k) {
            const auto& t = mesh_.faces[adjacency_.faces[k]];
            for (int w : t) {
                if (w == v || accepted[w]) continue;
                const int u = t[0] != v && t[0] != w ? t[0] : t[1] != v && t[1] != w ? t[1] : t[2];
                double nd = dv + (mesh_.vertices[w] - mesh_.vertices[v]).norm();
                if (method_ == Method::FastMarching && accepted[u]) nd = std::min(nd, triangleUpdate(w, v, u, cur));
                if (nd < cur[w]) {
                    cur[w] = nd;
                    heap.emplace(nd, w);
                }
            }
        }
    }
}

} // namespace topomatch
