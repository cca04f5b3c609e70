#include "relume/tools/reference.h"

int main(int argc, char** argv) { return relume::referenceMain(argc, argv); }
