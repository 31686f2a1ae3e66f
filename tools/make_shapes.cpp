// Writes the project's own small test shapes into a directory (what data/ holds), or one
// icosphere of radius 1 (for benchmarks).
//   make_shapes DIR
//   make_shapes --sphere SUBDIVISIONS OUT.off     (5: 20,480 triangles)
//   make_shapes --subdivide TIMES IN OUT.off      (each triangle into 4, TIMES times; IN's
//                                                 vertices keep their indices, so its truth holds)
#include "topomatch/io.h"
#include "topomatch/shapes.h"

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

using namespace topomatch;

int main(int argc, char** argv) {
    if (argc == 4 && std::string(argv[1]) == "--sphere") {
        const int n = std::atoi(argv[2]);
        if (n < 0 || n > 8) {
            std::fprintf(stderr, "make_shapes: --sphere %s: subdivisions 0 to 8\n", argv[2]);
            return 2;
        }
        try {
            writeMesh(argv[3], makeSphere(1.0, n));
        } catch (const std::exception& e) {
            std::fprintf(stderr, "make_shapes: %s\n", e.what());
            return 2;
        }
        return 0;
    }
    if (argc == 5 && std::string(argv[1]) == "--subdivide") {
        const int n = std::atoi(argv[2]);
        if (n < 1 || n > 5) {
            std::fprintf(stderr, "make_shapes: --subdivide %s: times 1 to 5\n", argv[2]);
            return 2;
        }
        try {
            writeMesh(argv[4], subdivideMidpoints(readMesh(argv[3]), n));
        } catch (const std::exception& e) {
            std::fprintf(stderr, "make_shapes: %s\n", e.what());
            return 2;
        }
        return 0;
    }
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_shapes DIR | make_shapes --sphere SUBDIVISIONS OUT.off | "
                             "make_shapes --subdivide TIMES IN OUT.off\n");
        return 2;
    }
    const std::string dir = argv[1];
    try {
        writeMesh(dir + "/sphere.off", makeSphere(1.0, 4));
        writeMesh(dir + "/torus.off", makeTorus(1.0, 0.35, 64, 32));
        writeMesh(dir + "/double_torus.off", makeDoubleTorus(1.0, 0.35, 0.06));
        // The capsule figure with its hands glued to its hips (genus 2), and with its arms free.
        const Mesh glued = makeCapsuleUnion(figureCapsules(true), 0.025);
        const Mesh free = makeCapsuleUnion(figureCapsules(false), 0.025);
        writeMesh(dir + "/figure_glued.off", glued);
        writeMesh(dir + "/figure_free.off", free);
        // The demo pair's ground truth by construction (eval --gt vts:figure_glued.vts,figure_free.vts):
        // every vertex of the glued figure (1-based, as .vts files are), its vertex on the free
        // one, and beside it the mirrored truth (left and right swapped).
        const auto vts = [&](const std::string& path, const std::vector<int>& vertices) {
            std::string text;
            for (int v : vertices) text += std::to_string(v + 1) + "\n";
            writeTextFile(path, text);
        };
        std::vector<int> all(glued.vertices.size());
        for (std::size_t v = 0; v < all.size(); ++v) all[v] = int(v);
        vts(dir + "/figure_glued.vts", all);
        vts(dir + "/figure_free.vts", figureCorrespondence(glued, true, free, false));
        vts(dir + "/figure_free.sym.vts", figureCorrespondence(glued, true, free, false, true));
        // The figure with its arms pressed along its torso (glued, genus 0 like the free one),
        // and its truth onto the free figure: vts:figure_arms_fused.vts,figure_arms_fused_free.vts.
        const Mesh fused = makeCapsuleUnion(figureCapsules(FigurePose::ArmsAlongTorso), 0.025);
        writeMesh(dir + "/figure_arms_fused.off", fused);
        std::vector<int> allFused(fused.vertices.size());
        for (std::size_t v = 0; v < allFused.size(); ++v) allFused[v] = int(v);
        vts(dir + "/figure_arms_fused.vts", allFused);
        vts(dir + "/figure_arms_fused_free.vts", figureCorrespondence(fused, FigurePose::ArmsAlongTorso, free, FigurePose::Free));
        vts(dir + "/figure_arms_fused_free.sym.vts",
            figureCorrespondence(fused, FigurePose::ArmsAlongTorso, free, FigurePose::Free, true));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_shapes: %s\n", e.what());
        return 1;
    }
    return 0;
}
