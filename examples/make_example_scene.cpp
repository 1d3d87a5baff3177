// Renders the example normal image that ships in examples/ from an analytic scene, so the repo's
// demo input is made by the project itself: make_example_scene OUT.png [SIZE]
#include <cstdio>
#include <exception>
#include <string>

#include "basrelief/io.h"
#include "basrelief/render.h"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: make_example_scene OUT.png [SIZE]\n");
    return 2;
  }
  try {
    const int size = argc > 2 ? std::stoi(argv[2]) : 256;
    const auto image = basrelief::render_analytic_normals(basrelief::medallion_scene(), size, size);
    basrelief::save_normal_image(argv[1], image, 8);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "make_example_scene: %s\n", e.what());
    return 1;
  }
  return 0;
}
