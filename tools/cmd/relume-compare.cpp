#include "relume/tools/compare.h"

int main(int argc, char** argv) { return relume::compareMain(argc, argv); }
