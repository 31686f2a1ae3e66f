// Uses the installed library as a user would: a torus made by topomatch, matched to a copy of
// itself with shuffled vertices; exits 0 if at least 95% of the vertices map to their own copy.
#include <topomatch/method.h>
#include <topomatch/shapes.h>

#include <cstdio>
#include <numeric>
#include <random>

int main() {
    const topomatch::Mesh a = topomatch::makeTorus(1.0, 0.35, 48, 24);
    std::vector<int> order(a.vertices.size()); // b's vertex i is a's vertex order[i]
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), std::mt19937(7));
    std::vector<int> where(order.size());
    topomatch::Mesh b;
    for (std::size_t i = 0; i < order.size(); ++i) {
        b.vertices.push_back(a.vertices[std::size_t(order[i])]);
        where[std::size_t(order[i])] = int(i);
    }
    for (const auto& f : a.faces) b.faces.push_back({where[std::size_t(f[0])], where[std::size_t(f[1])], where[std::size_t(f[2])]});
    topomatch::MethodOptions o;
    o.side = topomatch::SideMode::None;
    o.match.samples = 40;
    const topomatch::MethodResult r = topomatch::matchShapes(a, b, o);
    std::size_t right = 0;
    for (std::size_t v = 0; v < a.vertices.size(); ++v) right += r.dense[v] == where[v];
    const double share = double(right) / double(a.vertices.size());
    std::printf("consumer: %zu of %zu vertices mapped to their copy (%.1f%%)\n", right, a.vertices.size(), 100 * share);
    return share >= 0.95 ? 0 : 1;
}
