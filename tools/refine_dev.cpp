// Development tool: refines a sparse map file with refineMap() and writes the dense map.
//   refine_dev SOURCE TARGET SPARSE_MAP OUT_MAP [none]
// "none" as fifth argument: no seed (the seedless starts only).
#include "topomatch/io.h"
#include "topomatch/refine.h"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

int main(int argc, char** argv) {
    if (argc < 5) {
        std::fprintf(stderr, "usage: refine_dev SOURCE TARGET SPARSE_MAP OUT_MAP [none]\n");
        return 2;
    }
    try {
        const topomatch::Mesh s = topomatch::readMesh(argv[1]), t = topomatch::readMesh(argv[2]);
        std::vector<std::pair<int, int>> pairs;
        if (argc < 6 || std::string(argv[5]) != "none") {
            std::ifstream in(argv[3]);
            std::string line;
            while (std::getline(in, line)) {
                if (line.empty() || line[0] == '#') continue;
                std::istringstream row(line);
                int a, b;
                if (row >> a >> b) pairs.emplace_back(a, b);
            }
        }
        topomatch::RefineOptions o;
        if (const char* h = std::getenv("HYP")) o.hypothesis_vertices = std::atoi(h);
        if (const char* h = std::getenv("LAST")) o.last_shell = std::atoi(h);
        if (const char* h = std::getenv("MAXV")) o.max_vertices = std::atoi(h);
        if (const char* h = std::getenv("ONLY")) o.only_starts = {h};
        if (const char* h = std::getenv("FIN")) o.finalists = std::atoi(h);
        if (const char* h = std::getenv("WN")) o.normal_weight = std::atof(h);
        if (const char* h = std::getenv("WS")) o.spectral_weight = std::atof(h);
        if (const char* h = std::getenv("MU")) o.smoothness = std::atof(h);
        if (const char* h = std::getenv("WA")) o.anchor_weight = std::atof(h);
        if (const char* h = std::getenv("FADE")) o.anchor_fade = std::atof(h);
        if (const char* h = std::getenv("SD")) o.spectral_dimensions = std::atoi(h);
        if (const char* h = std::getenv("ARAP")) o.arap = std::atoi(h) != 0;
        std::vector<std::vector<std::pair<int, int>>> alternatives;
        if (const char* h = std::getenv("ALT")) { // comma-separated sparse map files
            std::stringstream list(h);
            std::string file;
            while (std::getline(list, file, ',')) {
                alternatives.emplace_back();
                std::ifstream in(file);
                std::string line;
                while (std::getline(in, line)) {
                    if (line.empty() || line[0] == '#') continue;
                    std::istringstream row(line);
                    int a, b;
                    if (row >> a >> b) alternatives.back().emplace_back(a, b);
                }
            }
        }
        const topomatch::Refinement r = topomatch::refineMap(s, t, pairs, o, alternatives);
        for (const auto& h : r.hypotheses)
            std::printf("  %-10s %.5f %.5f  bend %.5f %.5f  reverse %.5f%s\n", h.name.c_str(), h.energy, h.fine_energy, h.bending,
                        h.fine_bending, h.reverse_energy, h.won ? " *" : "");
        std::printf("deformation %s, direction %s\n", r.deformation.c_str(), r.direction.c_str());
        std::printf("energy %.5f, %zu shells to k=%d, %zu/%zu vertices, %.2f s\n", r.energy, r.shells.size(),
                    r.shells.back(), r.source_vertices, r.target_vertices, r.seconds);
        for (const auto& [name, sec] : r.stage_seconds) std::printf("  %s %.2f s\n", name.c_str(), sec);
        topomatch::writeMap(argv[4], r.dense);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "refine_dev: %s\n", e.what());
        return 2;
    }
    return 0;
}
