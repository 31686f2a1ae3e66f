// Writes the project's own small test shapes into a directory (what data/ holds).
//   make_shapes DIR
#include "topomatch/io.h"
#include "topomatch/shapes.h"

#include <cstdio>
#include <string>

using namespace topomatch;

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: make_shapes DIR\n");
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
