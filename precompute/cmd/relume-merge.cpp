#include "relume/precompute/merge.h"

int main(int argc, char** argv) {
    return relume::mergeMain(argc, argv);
}
