#include "relume/live/player_main.h"

int main(int argc, char** argv) {
    return relume::playerMain(argc, argv);
}
