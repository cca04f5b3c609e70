#include "relume/precompute/precompute.h"

int main(int argc, char** argv) {
    return relume::precomputeMain(argc, argv);
}
