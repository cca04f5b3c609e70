#include "relume/player/player.h"

int main(int argc, char** argv) {
    return relume::playerMain(argc, argv);
}
