#include "relume/tools/inspect.h"

int main(int argc, char** argv) { return relume::inspectMain(argc, argv); }
