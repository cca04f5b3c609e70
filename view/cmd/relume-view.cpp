#include "relume/view/view.h"

int main(int argc, char** argv) {
    return relume::viewMain(argc, argv);
}
