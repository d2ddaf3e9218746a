/* include/tsubu.h as C11 (built by ffi/tests/c_abi.rs with -std=c11 -Wall -Wextra -Wpedantic
 * -Werror): the types are usable, the enum typedefs are 32-bit, a world round-trips. */
#include <assert.h>
#include <stdio.h>
#include <string.h>

#include "tsubu.h"
#include "tsubu.h" /* the include guard works */

static_assert(sizeof(tsubu_result) == 4, "tsubu_result is a uint32_t");
static_assert(sizeof(tsubu_vec3) == 3 * sizeof(double), "tsubu_vec3 is three doubles");
static_assert(TSUBU_RESULT_OK == 0, "OK is 0");

int main(void) {
    if (strcmp(tsubu_version(), TSUBU_VERSION_STRING) != 0) return 1;
    struct tsubu_world_config cfg; /* the struct tags exist too */
    const tsubu_vec3 lo = {0, 0, 0}, hi = {0.1, 0.1, 0.1};
    if (tsubu_world_config_init(&cfg, 1e-5, lo, hi, 1e-3, 4) != TSUBU_RESULT_OK) return 2;
    tsubu_world *w = NULL;
    if (tsubu_world_new(&cfg, &w) != TSUBU_RESULT_OK) return 3;
    const tsubu_world *cw = w; /* read-only calls take const handles */
    size_t n = 1;
    if (tsubu_world_particle_count(cw, &n) != TSUBU_RESULT_OK || n != 0) return 4;
    tsubu_world_free(w);
    printf("c11: ok\n");
    return 0;
}
