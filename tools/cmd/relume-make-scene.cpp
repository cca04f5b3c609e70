#include "relume/tools/make_scene.h"

int main(int argc, char** argv) { return relume::makeSceneMain(argc, argv); }
