#include "relume/compact/compact.h"

int main(int argc, char** argv) {
    return relume::compactMain(argc, argv);
}
