/*
 * fp_traps.c: run one program of examples-c/ with the floating-point traps that OpenFOAM
 * (FOAM_SIGFPE) and other hosts switch on: an invalid operation, a division by zero or an
 * overflow anywhere inside tsubu then kills the program with SIGFPE, even in a result that is
 * thrown away. EXAMPLE is the example's source file, e.g. -DEXAMPLE='"examples-c/pour.c"'
 * (found through -I on the repository root); its main is renamed and called from here.
 */
#define _GNU_SOURCE
#include <fenv.h>

#define main tsubu_example_main
#include EXAMPLE
#undef main

int main(void) {
    if (feenableexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW) == -1) {
        fprintf(stderr, "fp_traps: feenableexcept failed\n");
        return 2;
    }
    return tsubu_example_main();
}
