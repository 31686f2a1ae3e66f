// Writes the project's own small test shapes into a directory (what data/ holds), or one
// icosphere of radius 1 (for benchmarks).
//   make_shapes DIR
//   make_shapes --sphere SUBDIVISIONS OUT.off     (5: 20,480 triangles)
#include "topomatch/io.h"
#include "topomatch/shapes.h"

#include <cstdio>
#include <cstdlib>
#include <string>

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
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_shapes DIR | make_shapes --sphere SUBDIVISIONS OUT.off\n");
        return 2;
    }
    const std::string dir = argv[1];
    try {
        writeMesh(dir + "/sphere.off", makeSphere(1.0, 4));
        writeMesh(dir + "/torus.off", makeTorus(1.0, 0.35, 64, 32));
        writeMesh(dir + "/double_torus.off", makeDoubleTorus(1.0, 0.35, 0.06));
        // The capsule figure with its hands glued to its hips (genus 2), and with its arms free.
        writeMesh(dir + "/figure_glued.off", makeCapsuleUnion(figureCapsules(true), 0.025));
        writeMesh(dir + "/figure_free.off", makeCapsuleUnion(figureCapsules(false), 0.025));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_shapes: %s\n", e.what());
        return 1;
    }
    return 0;
}
