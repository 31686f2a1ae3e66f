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
        // A figure glued at the hands: arms bent to touch the hips (genus 2) ...
        const double r = 0.09;
        using V = Eigen::Vector3d;
        std::vector<Capsule> body = {
            {V(0, 0, 0.9), V(0, 0, 1.45), 0.17},      // torso
            {V(0, 0, 1.6), V(0, 0, 1.65), 0.12},      // head
            {V(-0.1, 0, 0.9), V(-0.15, 0, 0.0), r},   // legs
            {V(0.1, 0, 0.9), V(0.15, 0, 0.0), r},
        };
        auto glued = body;
        glued.push_back({V(-0.2, 0, 1.4), V(-0.42, 0, 1.1), 0.07}); // upper arms
        glued.push_back({V(0.2, 0, 1.4), V(0.42, 0, 1.1), 0.07});
        glued.push_back({V(-0.42, 0, 1.1), V(-0.2, 0, 0.8), 0.07}); // forearms onto the hips
        glued.push_back({V(0.42, 0, 1.1), V(0.2, 0, 0.8), 0.07});
        writeMesh(dir + "/figure_glued.off", makeCapsuleUnion(glued, 0.025));
        // ... and the same figure with the arms hanging free (genus 0).
        auto free = body;
        free.push_back({V(-0.2, 0, 1.4), V(-0.5, 0, 1.05), 0.07});
        free.push_back({V(0.2, 0, 1.4), V(0.5, 0, 1.05), 0.07});
        free.push_back({V(-0.5, 0, 1.05), V(-0.55, 0, 0.7), 0.07});
        free.push_back({V(0.5, 0, 1.05), V(0.55, 0, 0.7), 0.07});
        writeMesh(dir + "/figure_free.off", makeCapsuleUnion(free, 0.025));
    } catch (const std::exception& e) {
        std::fprintf(stderr, "make_shapes: %s\n", e.what());
        return 1;
    }
    return 0;
}
