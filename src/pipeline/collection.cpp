// Maps that agree over a collection (see collection.h), and the consistent batch (batch.h).
#include "topomatch/collection.h"

#include "batch_records.h"
#include "topomatch/batch.h"
#include "topomatch/io.h"
#include "topomatch/options.h"
#include "topomatch/sampling.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <nanoflann.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <mutex>
#include <random>
#include <set>

namespace fs = std::filesystem;

namespace topomatch {

namespace {
constexpr int kDescriptorPoints = 1024;
constexpr int kDescriptorQuantiles = 128;

/// A uniform double in [0, 1) from the generator's bits (not std::uniform_real_distribution,
/// whose sequence the standard leaves to the library).
double unit(std::mt19937_64& g) { return double(g() >> 11) * 0x1.0p-53; }
} // namespace

std::vector<double> shapeDescriptor(const Mesh& mesh) {
    std::vector<double> cumulative;
    cumulative.reserve(mesh.faces.size());
    double area = 0.0;
    for (const auto& f : mesh.faces) {
        const Eigen::Vector3d& a = mesh.vertices[std::size_t(f[0])];
        area += 0.5 * (mesh.vertices[std::size_t(f[1])] - a).cross(mesh.vertices[std::size_t(f[2])] - a).norm();
        cumulative.push_back(area);
    }
    if (!(area > 0.0)) throw InputError("the mesh has no area");
    std::mt19937_64 g(20261225);
    std::vector<Eigen::Vector3d> points(kDescriptorPoints);
    // Stratified along the faces' cumulative area: one point in each M-th of it, which spreads
    // the points evenly over the surface (the distribution is then close to the same for
    // another drawing or another face order).
    for (std::size_t i = 0; i < points.size(); ++i) {
        Eigen::Vector3d& p = points[i];
        const double pick = (double(i) + unit(g)) / double(points.size()) * area;
        const std::size_t t = std::size_t(std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin());
        const auto& f = mesh.faces[std::min(t, mesh.faces.size() - 1)];
        const double r1 = std::sqrt(unit(g)), r2 = unit(g);
        p = (1 - r1) * mesh.vertices[std::size_t(f[0])] + r1 * (1 - r2) * mesh.vertices[std::size_t(f[1])] +
            r1 * r2 * mesh.vertices[std::size_t(f[2])];
    }
    const double scale = 1.0 / std::sqrt(area);
    std::vector<double> d;
    d.reserve(std::size_t(kDescriptorPoints) * (kDescriptorPoints - 1) / 2);
    for (int i = 0; i < kDescriptorPoints; ++i)
        for (int j = i + 1; j < kDescriptorPoints; ++j) d.push_back((points[std::size_t(i)] - points[std::size_t(j)]).norm() * scale);
    std::sort(d.begin(), d.end());
    std::vector<double> q(kDescriptorQuantiles);
    for (int k = 0; k < kDescriptorQuantiles; ++k)
        q[std::size_t(k)] = d[std::min(d.size() - 1, std::size_t((k + 0.5) / kDescriptorQuantiles * double(d.size())))];
    return q;
}

double descriptorDistance(const std::vector<double>& a, const std::vector<double>& b) {
    const std::size_t n = std::min(a.size(), b.size());
    double sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) sum += std::abs(a[i] - b[i]);
    return n > 0 ? sum / double(n) : 0.0;
}

std::vector<std::pair<std::size_t, std::size_t>> shapeGraph(const std::vector<std::vector<double>>& descriptors,
                                                            int neighbours) {
    const std::size_t n = descriptors.size();
    std::vector<std::vector<double>> d(n, std::vector<double>(n, 0.0));
    for (std::size_t i = 0; i < n; ++i)
        for (std::size_t j = i + 1; j < n; ++j) d[i][j] = d[j][i] = descriptorDistance(descriptors[i], descriptors[j]);
    std::set<std::pair<std::size_t, std::size_t>> edges;
    for (std::size_t i = 0; i < n; ++i) {
        std::vector<std::size_t> others;
        for (std::size_t j = 0; j < n; ++j)
            if (j != i) others.push_back(j);
        std::stable_sort(others.begin(), others.end(), [&](std::size_t a, std::size_t b) { return d[i][a] < d[i][b]; });
        for (std::size_t k = 0; k < others.size() && k < std::size_t(std::max(0, neighbours)); ++k)
            edges.insert({std::min(i, others[k]), std::max(i, others[k])});
    }
    // Prim's tree, so that every shape is reached (ties to the lower index).
    if (n > 1) {
        std::vector<char> in(n, 0);
        std::vector<double> best(n, std::numeric_limits<double>::infinity());
        std::vector<std::size_t> from(n, 0);
        best[0] = 0.0;
        for (std::size_t step = 0; step < n; ++step) {
            std::size_t u = n;
            for (std::size_t v = 0; v < n; ++v)
                if (!in[v] && (u == n || best[v] < best[u])) u = v;
            in[u] = 1;
            if (step > 0) edges.insert({std::min(u, from[u]), std::max(u, from[u])});
            for (std::size_t v = 0; v < n; ++v)
                if (!in[v] && d[u][v] < best[v]) best[v] = d[u][v], from[v] = u;
        }
    }
    return {edges.begin(), edges.end()};
}

std::vector<int> composeMaps(const std::vector<int>& ab, const std::vector<int>& bc) {
    std::vector<int> ac(ab.size(), -1);
    for (std::size_t v = 0; v < ab.size(); ++v)
        if (ab[v] >= 0 && std::size_t(ab[v]) < bc.size()) ac[v] = bc[std::size_t(ab[v])];
    return ac;
}

namespace {
/// Points of a mesh by index, for nanoflann.
struct PointCloud {
    const std::vector<Eigen::Vector3d>* points;
    std::vector<int> ids; ///< the mesh vertices in the tree
    std::size_t kdtree_get_point_count() const { return ids.size(); }
    double kdtree_get_pt(std::size_t i, std::size_t d) const { return (*points)[std::size_t(ids[i])][int(d)]; }
    template <class B> bool kdtree_get_bbox(B&) const { return false; }
};
} // namespace

std::vector<int> invertMap(const Mesh& target, const std::vector<int>& ab) {
    // The vertices of b that are images, each with the lowest vertex of a mapped onto it.
    std::vector<int> from(target.vertices.size(), -1);
    for (std::size_t v = 0; v < ab.size(); ++v)
        if (ab[v] >= 0 && std::size_t(ab[v]) < from.size() && from[std::size_t(ab[v])] < 0) from[std::size_t(ab[v])] = int(v);
    PointCloud cloud{&target.vertices, {}};
    for (std::size_t w = 0; w < from.size(); ++w)
        if (from[w] >= 0) cloud.ids.push_back(int(w));
    std::vector<int> ba(target.vertices.size(), -1);
    if (cloud.ids.empty()) return ba;
    using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>, PointCloud, 3, std::size_t>;
    Tree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    tree.buildIndex();
    for (std::size_t w = 0; w < target.vertices.size(); ++w) {
        std::size_t nearest = 0;
        double d2 = 0.0;
        tree.knnSearch(target.vertices[w].data(), 1, &nearest, &d2);
        ba[w] = from[std::size_t(cloud.ids[nearest])];
    }
    return ba;
}

double cycleError(const Mesh& mesh, const std::vector<int>& around) {
    const double area = surfaceArea(mesh);
    double sum = 0.0;
    std::size_t count = 0;
    for (std::size_t v = 0; v < around.size() && v < mesh.vertices.size(); ++v)
        if (around[v] >= 0 && std::size_t(around[v]) < mesh.vertices.size()) {
            sum += (mesh.vertices[std::size_t(around[v])] - mesh.vertices[v]).norm();
            ++count;
        }
    return count > 0 && area > 0 ? sum / double(count) / std::sqrt(area) : 0.0;
}

std::vector<std::size_t> hubOrder(std::size_t shapes, const std::map<std::pair<std::size_t, std::size_t>, double>& fit,
                                  const std::vector<std::size_t>& among) {
    std::vector<std::vector<double>> of(shapes);
    for (const auto& [e, f] : fit)
        if (e.first < shapes && e.second < shapes) of[e.first].push_back(f), of[e.second].push_back(f);
    std::vector<std::size_t> order;
    std::vector<double> median(shapes, std::numeric_limits<double>::infinity());
    for (std::size_t i = 0; i < shapes; ++i) {
        if (!among.empty() && std::find(among.begin(), among.end(), i) == among.end()) continue;
        order.push_back(i);
        if (of[i].empty()) continue;
        std::sort(of[i].begin(), of[i].end());
        const std::size_t n = of[i].size();
        median[i] = n % 2 ? of[i][n / 2] : 0.5 * (of[i][n / 2 - 1] + of[i][n / 2]);
    }
    std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return median[x] < median[y]; });
    return order;
}

std::size_t hubShape(std::size_t shapes, const std::map<std::pair<std::size_t, std::size_t>, double>& fit,
                     const std::vector<std::size_t>& among) {
    const std::vector<std::size_t> order = hubOrder(shapes, fit, among);
    return order.empty() ? 0 : order.front();
}

namespace {
/// Dijkstra from `from` over the edges of cost at most `limit` (not (from, to)): the least sum
/// (`bottleneck`: the least largest cost instead) to each vertex and the vertex before it.
std::vector<std::size_t> leastPath(std::size_t shapes, const std::map<std::pair<std::size_t, std::size_t>, double>& cost,
                                   std::size_t from, std::size_t to, double limit, bool bottleneck, double* value) {
    std::vector<std::vector<std::pair<std::size_t, double>>> out(shapes);
    for (const auto& [e, c] : cost)
        if (e.first < shapes && e.second < shapes && !(e.first == from && e.second == to) && c <= limit)
            out[e.first].emplace_back(e.second, c);
    std::vector<double> dist(shapes, std::numeric_limits<double>::infinity());
    std::vector<std::size_t> prev(shapes, shapes);
    std::set<std::pair<double, std::size_t>> queue;
    dist[from] = 0.0;
    queue.insert({0.0, from});
    while (!queue.empty()) {
        const auto [du, u] = *queue.begin();
        queue.erase(queue.begin());
        if (u == to) break;
        for (const auto& [v, c] : out[u]) {
            const double dv = bottleneck ? std::max(du, c) : du + c;
            if (dv < dist[v]) {
                queue.erase({dist[v], v});
                dist[v] = dv;
                prev[v] = u;
                queue.insert({dist[v], v});
            }
        }
    }
    *value = dist[to];
    if (from == to || prev[to] == shapes) return {};
    std::vector<std::size_t> path{to};
    while (path.back() != from) path.push_back(prev[path.back()]);
    std::reverse(path.begin(), path.end());
    return path;
}
} // namespace

std::vector<std::size_t> reliablePath(std::size_t shapes, const std::map<std::pair<std::size_t, std::size_t>, double>& cost,
                                      std::size_t from, std::size_t to) {
    if (from >= shapes || to >= shapes) return {};
    double worst = 0.0, sum = 0.0;
    if (leastPath(shapes, cost, from, to, std::numeric_limits<double>::infinity(), true, &worst).empty()) return {};
    return leastPath(shapes, cost, from, to, worst, false, &sum);
}

} // namespace topomatch
