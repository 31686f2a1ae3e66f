// Files to inspect a match with (see pictures.h).
#include "topomatch/pictures.h"

#include "topomatch/io.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

namespace topomatch {

std::vector<Color> positionColors(const Mesh& mesh) {
    std::vector<Color> out(mesh.vertices.size());
    if (mesh.vertices.empty()) return out;
    const auto [lo, hi] = bounds(mesh);
    const Eigen::Vector3d ext = (hi - lo).cwiseMax(1e-300);
    for (std::size_t v = 0; v < out.size(); ++v) {
        const Eigen::Vector3d q = (mesh.vertices[v] - lo).cwiseQuotient(ext);
        for (int k = 0; k < 3; ++k) out[v][std::size_t(k)] = std::uint8_t(std::lround(40.0 + 215.0 * std::clamp(q[k], 0.0, 1.0)));
    }
    return out;
}

std::vector<Color> pulledColors(const std::vector<int>& map, const std::vector<Color>& targetColors) {
    std::vector<Color> out(map.size(), Color{128, 128, 128});
    for (std::size_t v = 0; v < map.size(); ++v)
        if (map[v] >= 0 && std::size_t(map[v]) < targetColors.size()) out[v] = targetColors[std::size_t(map[v])];
    return out;
}

SideBySide sideBySide(const Mesh& first, const std::vector<Color>& firstColors, const Mesh& second,
                      const std::vector<Color>& secondColors, const std::vector<int>& a, const std::vector<int>& b) {
    if (a.size() != b.size()) throw std::invalid_argument("sideBySide: one second vertex per first vertex");
    SideBySide s;
    s.mesh = first;
    s.colors = firstColors;
    const auto [lo1, hi1] = bounds(first);
    const auto [lo2, hi2] = bounds(second);
    const double gap = 0.25 * std::max((hi1 - lo1).maxCoeff(), (hi2 - lo2).maxCoeff());
    const Eigen::Vector3d shift(hi1.x() - lo2.x() + gap, 0.5 * (lo1.y() + hi1.y() - lo2.y() - hi2.y()),
                                0.5 * (lo1.z() + hi1.z() - lo2.z() - hi2.z()));
    const int base = int(first.vertices.size());
    for (const auto& p : second.vertices) s.mesh.vertices.push_back(p + shift);
    for (const auto& f : second.faces) s.mesh.faces.push_back({f[0] + base, f[1] + base, f[2] + base});
    s.colors.insert(s.colors.end(), secondColors.begin(), secondColors.end());
    for (std::size_t k = 0; k < a.size(); ++k) s.segments.push_back({a[k], b[k] + base});
    return s;
}

std::vector<std::string> pictureFiles(const std::string& directory) {
    std::vector<std::string> out;
    for (const char* name : {"source_level.ply", "target_level.ply", "source_colored.ply", "target_colored.ply",
                             "matches.ply", "matches.obj"})
        out.push_back((std::filesystem::path(directory) / name).string());
    return out;
}

void writePictures(const std::string& directory, const Mesh& source, const Mesh& target, const std::vector<int>& dense,
                   const std::vector<int>& sourceSamples, const std::vector<int>& targetSamples,
                   const Mesh* sourceLevel, const Mesh* targetLevel) {
    namespace fs = std::filesystem;
    const auto at = [&](const char* name) { return (fs::path(directory) / name).string(); };
    if (sourceLevel && !sourceLevel->vertices.empty()) writeMesh(at("source_level.ply"), *sourceLevel);
    if (targetLevel && !targetLevel->vertices.empty()) writeMesh(at("target_level.ply"), *targetLevel);
    const std::vector<Color> ct = positionColors(target), cs = pulledColors(dense, ct);
    writeMesh(at("source_colored.ply"), source, cs);
    writeMesh(at("target_colored.ply"), target, ct);
    const SideBySide both = sideBySide(source, cs, target, ct, sourceSamples, targetSamples);
    writeMesh(at("matches.ply"), both.mesh, both.colors, both.segments);
    writeMesh(at("matches.obj"), both.mesh, both.colors, both.segments);
}

} // namespace topomatch
