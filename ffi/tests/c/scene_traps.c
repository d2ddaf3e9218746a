/*
 * scene_traps.c: load a scene file through the C ABI and step it, optionally with the
 * floating-point traps that OpenFOAM (FOAM_SIGFPE) and other hosts switch on.
 *
 *   scene_traps SCENE MAX_STEPS trap|plain
 *
 * Steps min(MAX_STEPS, the scene's step count) and prints "hash 0x...". Under "trap" an
 * invalid operation, a division by zero or an overflow inside tsubu kills it with SIGFPE.
 */
#define _GNU_SOURCE
#include <fenv.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsubu.h"

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: scene_traps SCENE MAX_STEPS trap|plain\n");
        return 2;
    }
    if (strcmp(argv[3], "trap") == 0 &&
        feenableexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW) == -1) {
        fprintf(stderr, "scene_traps: feenableexcept failed\n");
        return 2;
    }
    uint64_t steps = 0, max = strtoull(argv[2], NULL, 10), hash = 0;
    tsubu_world *w = NULL;
    char d[512];
    if (tsubu_world_from_scene_file(argv[1], &steps, &w) != TSUBU_RESULT_OK) {
        tsubu_last_error(d, sizeof d);
        fprintf(stderr, "scene_traps: %s: %s\n", argv[1], d);
        return 1;
    }
    if (steps > max) steps = max;
    if (tsubu_world_step(w, steps) != TSUBU_RESULT_OK ||
        tsubu_world_state_hash(w, &hash) != TSUBU_RESULT_OK) {
        tsubu_last_error(d, sizeof d);
        fprintf(stderr, "scene_traps: %s: %s\n", argv[1], d);
        tsubu_world_free(w);
        return 1;
    }
    printf("steps %" PRIu64 " hash 0x%016" PRIx64 "\n", steps, hash);
    tsubu_world_free(w);
    return 0;
}
