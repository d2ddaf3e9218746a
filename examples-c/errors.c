/*
 * errors.c: provokes each documented error of the C ABI and checks the result code, its static
 * message and the detail of tsubu_world_last_error / tsubu_last_error; checks too that every
 * failing call left the world as it was (same state hash).
 *
 * Build (from the repository root, after `cargo build --release -p tsubu-ffi`):
 *   gcc -std=c11 -Wall -Wextra -Wpedantic -Werror -Iinclude examples-c/errors.c \
 *       target/release/libtsubu_ffi.a -lpthread -ldl -lm -o errors
 */
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tsubu.h"

static int failures = 0, checks = 0;

#define CHECK(call)                                                                          \
    do {                                                                                     \
        tsubu_result r_ = (call);                                                            \
        if (r_ != TSUBU_RESULT_OK) {                                                         \
            char d_[512];                                                                    \
            tsubu_last_error(d_, sizeof d_);                                                 \
            fprintf(stderr, "%s:%d: %s: %s\n  %s\n", __FILE__, __LINE__, #call,              \
                    tsubu_result_message(r_), d_);                                           \
            exit(1);                                                                         \
        }                                                                                    \
    } while (0)

/* Check that `got` is `want` and that the detail (the world's when `w` is given, else the
 * thread's) contains `detail`. */
static void expect_at(int line, const char *what, tsubu_result got, tsubu_result want,
                      const tsubu_world *w, const char *detail) {
    char buf[512] = "";
    if (w != NULL) {
        if (tsubu_world_last_error(w, buf, sizeof buf) != TSUBU_RESULT_OK) strcpy(buf, "?");
    } else {
        if (tsubu_last_error(buf, sizeof buf) != TSUBU_RESULT_OK) strcpy(buf, "?");
    }
    checks++;
    if (got != want || strstr(buf, detail) == NULL) {
        failures++;
        printf("FAIL line %d: %s: got %u (%s), want %u (%s)\n  detail: %s\n  wanted in it: %s\n",
               line, what, (unsigned)got, tsubu_result_message(got), (unsigned)want,
               tsubu_result_message(want), buf, detail);
    } else {
        printf("ok   %-32s %-30s -> %s\n", what, tsubu_result_message(got), buf);
    }
}
#define EXPECT(call, want, w, detail) expect_at(__LINE__, #call, (call), (want), (w), (detail))

static void expect_true(int line, int cond, const char *what) {
    checks++;
    if (!cond) {
        failures++;
        printf("FAIL line %d: %s\n", line, what);
    }
}
#define TRUE(cond) expect_true(__LINE__, (cond), #cond)

static tsubu_vec3 v3(double x, double y, double z) {
    tsubu_vec3 v = {x, y, z};
    return v;
}

static uint64_t hash_of(const tsubu_world *w) {
    uint64_t h = 0;
    CHECK(tsubu_world_state_hash(w, &h));
    return h;
}

/* A world of `capacity` particles, one elastic material (index 0) and one rigid (index 1). */
static tsubu_world *make_world(double dt, uint32_t capacity, uint32_t on_exit) {
    tsubu_world_config cfg;
    CHECK(tsubu_world_config_init(&cfg, dt, v3(0, 0, 0), v3(0.1, 0.1, 0.1), 1e-3, capacity));
    cfg.on_exit = on_exit;
    tsubu_world *w = NULL;
    CHECK(tsubu_world_new(&cfg, &w));
    const tsubu_material glass = {5e6, 0.3, 2500.0, 0};
    const tsubu_material wall = {0.0, 0.25, 0.0, 1};
    uint32_t m;
    CHECK(tsubu_world_add_material(w, &glass, &m));
    CHECK(tsubu_world_add_material(w, &wall, &m));
    return w;
}

int main(void) {
    printf("tsubu %s (header %s): each documented error\n", tsubu_version(),
           TSUBU_VERSION_STRING);
    TRUE(strcmp(tsubu_version(), TSUBU_VERSION_STRING) == 0);
    TRUE(strcmp(tsubu_result_message(TSUBU_RESULT_OK), "ok") == 0);
    TRUE(strcmp(tsubu_result_message(999), "unknown result code") == 0);

    tsubu_world *w = make_world(1e-5, 2, TSUBU_EXIT_POLICY_ERROR);
    uint32_t id0, id1, id;
    tsubu_particle p = tsubu_particle_at(v3(0.05, 0.05, 0.05), 1e-3, 0);
    CHECK(tsubu_world_add_particle(w, &p, &id0));
    p.position.x = 0.06;
    CHECK(tsubu_world_add_particle(w, &p, &id1));
    const uint64_t h0 = hash_of(w);

    /* NULL */
    tsubu_world *none = NULL;
    EXPECT(tsubu_world_new(NULL, &none), TSUBU_RESULT_NULL_ARGUMENT, NULL, "config is NULL");
    TRUE(none == NULL);
    EXPECT(tsubu_world_step(NULL, 1), TSUBU_RESULT_NULL_ARGUMENT, NULL, "world is NULL");
    EXPECT(tsubu_world_positions(w, NULL), TSUBU_RESULT_NULL_ARGUMENT, w, "out is NULL");
    EXPECT(tsubu_world_add_particle(w, NULL, &id), TSUBU_RESULT_NULL_ARGUMENT, w,
           "particle is NULL");
    EXPECT(tsubu_world_set_external_loads(w, NULL, NULL, 2), TSUBU_RESULT_NULL_ARGUMENT, w,
           "forces is NULL");
    tsubu_world_free(NULL); /* a no-op */

    /* Invalid arguments: ranges, lengths, enum values */
    tsubu_world_config cfg;
    CHECK(tsubu_world_config_init(&cfg, -1.0, v3(0, 0, 0), v3(1, 1, 1), 1e-3, 10));
    EXPECT(tsubu_world_new(&cfg, &none), TSUBU_RESULT_INVALID_ARGUMENT, NULL, "time step dt");
    CHECK(tsubu_world_config_init(&cfg, 1e-5, v3(0, 0, 0), v3(1, 1, 1), 1e-3, 10));
    cfg.contact.rolling = 7;
    EXPECT(tsubu_world_new(&cfg, &none), TSUBU_RESULT_INVALID_ARGUMENT, NULL,
           "config.contact.rolling = 7");
    p.radius = -1e-3;
    EXPECT(tsubu_world_add_particle(w, &p, &id), TSUBU_RESULT_INVALID_ARGUMENT, w,
           "particle radius");
    p.radius = 1e-3;
    const tsubu_vec3 three[3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    EXPECT(tsubu_world_set_external_loads(w, three, NULL, 3), TSUBU_RESULT_INVALID_ARGUMENT, w,
           "len is 3 but the world holds 2 particles");
    tsubu_vec3 small[1];
    EXPECT(tsubu_world_copy_positions(w, small, 1), TSUBU_RESULT_INVALID_ARGUMENT, w,
           "dst holds 1 values but there are 2 particles");
    TRUE(hash_of(w) == h0);

    /* Non-finite input: nothing changes */
    p.position.y = NAN;
    EXPECT(tsubu_world_add_particle(w, &p, &id), TSUBU_RESULT_NON_FINITE, w,
           "non-finite position");
    p.position.y = 0.05;
    tsubu_vec3 loads[2] = {{0.0, 0.0, 1e-3}, {0.0, 0.0, INFINITY}};
    EXPECT(tsubu_world_set_external_loads(w, loads, NULL, 2), TSUBU_RESULT_NON_FINITE, w,
           "non-finite external force.z: inf of particle id");
    TRUE(hash_of(w) == h0); /* the finite first load was not applied either */
    EXPECT(tsubu_world_set_external_load(w, id0, v3(NAN, 0, 0), v3(0, 0, 0)),
           TSUBU_RESULT_NON_FINITE, w, "external force.x");
    TRUE(hash_of(w) == h0);

    /* Capacity (2 particles) */
    p.position.x = 0.07;
    EXPECT(tsubu_world_add_particle(w, &p, &id), TSUBU_RESULT_CAPACITY, w,
           "capacity of particles exceeded: 3 needed, capacity 2");
    TRUE(hash_of(w) == h0);

    /* Bad id */
    tsubu_particle_state s;
    EXPECT(tsubu_world_get_particle(w, 12345, &s), TSUBU_RESULT_BAD_ID, w,
           "no particle with id 12345");
    const uint32_t some_ids[2] = {id1, 99};
    const tsubu_vec3 two[2] = {{0, 0, 1e-3}, {0, 0, 1e-3}};
    EXPECT(tsubu_world_set_external_loads_by_id(w, some_ids, two, NULL, 2), TSUBU_RESULT_BAD_ID,
           w, "ids[1]: no particle with id 99");
    TRUE(hash_of(w) == h0);

    /* Unknown material, unsupported (a particle of the rigid material), outside the domain */
    tsubu_world *w3 = make_world(1e-5, 4, TSUBU_EXIT_POLICY_ERROR);
    p.material = 7;
    EXPECT(tsubu_world_add_particle(w3, &p, &id), TSUBU_RESULT_UNKNOWN_MATERIAL, w3,
           "unknown material index 7");
    p.material = 1;
    EXPECT(tsubu_world_add_particle(w3, &p, &id), TSUBU_RESULT_UNSUPPORTED, w3,
           "a particle of a rigid material");
    p.material = 0;
    p.position.z = 0.2;
    EXPECT(tsubu_world_add_particle(w3, &p, &id), TSUBU_RESULT_OUT_OF_DOMAIN, w3,
           "left the domain");
    size_t count = 99;
    CHECK(tsubu_world_particle_count(w3, &count));
    TRUE(count == 0);
    tsubu_world_free(w3);

    /* Time step too large: refused before anything moved; the world stays usable */
    tsubu_world *w2 = make_world(1e-3, 4, TSUBU_EXIT_POLICY_ERROR);
    p.position = v3(0.05, 0.05, 0.05);
    CHECK(tsubu_world_add_particle(w2, &p, &id));
    const uint64_t h2 = hash_of(w2);
    EXPECT(tsubu_world_step(w2, 10), TSUBU_RESULT_UNSTABLE_TIMESTEP, w2, "too large");
    uint32_t poisoned = 1;
    CHECK(tsubu_world_is_poisoned(w2, &poisoned));
    TRUE(poisoned == 0);
    TRUE(hash_of(w2) == h2);
    tsubu_world_free(w2);

    /* Out of domain during a step: names the particle; the world is poisoned afterwards */
    tsubu_world *w4 = make_world(1e-5, 4, TSUBU_EXIT_POLICY_ERROR);
    p.position = v3(0.05, 0.05, 0.001);
    p.velocity = v3(0.0, 0.0, -1.0);
    uint32_t falling;
    CHECK(tsubu_world_add_particle(w4, &p, &falling));
    char want[64];
    snprintf(want, sizeof want, "particle id %" PRIu32 " left the domain", falling);
    EXPECT(tsubu_world_step(w4, 1000), TSUBU_RESULT_OUT_OF_DOMAIN, w4, want);
    EXPECT(tsubu_world_step(w4, 1), TSUBU_RESULT_POISONED, w4, "failed in an earlier step");
    CHECK(tsubu_world_is_poisoned(w4, &poisoned));
    TRUE(poisoned == 1);
    CHECK(tsubu_world_get_particle(w4, falling, &s)); /* still readable */
    TRUE(s.position.z < 0.0);
    tsubu_world_free(w4);

    /* Stale id: a particle removed at an outlet */
    tsubu_world *w5 = make_world(1e-5, 4, TSUBU_EXIT_POLICY_REMOVE);
    CHECK(tsubu_world_add_particle(w5, &p, &falling));
    CHECK(tsubu_world_step(w5, 1000));
    uint64_t removed = 0;
    CHECK(tsubu_world_removed_count(w5, &removed));
    TRUE(removed == 1);
    snprintf(want, sizeof want, "no particle with id %" PRIu32, falling);
    EXPECT(tsubu_world_get_particle(w5, falling, &s), TSUBU_RESULT_BAD_ID, w5, want);
    tsubu_world_free(w5);

    /* The error buffers themselves */
    char tiny[8];
    CHECK(tsubu_world_last_error(w, tiny, sizeof tiny));
    TRUE(strlen(tiny) == sizeof tiny - 1); /* truncated, NUL-terminated */
    TRUE(tsubu_world_last_error(w, tiny, 0) == TSUBU_RESULT_INVALID_ARGUMENT);
    TRUE(tsubu_world_last_error(w, NULL, 8) == TSUBU_RESULT_NULL_ARGUMENT);
    TRUE(tsubu_last_error(NULL, 8) == TSUBU_RESULT_NULL_ARGUMENT);

    TRUE(hash_of(w) == h0);
    tsubu_world_free(w);
    printf("errors: %d passed, %d failed\n", checks - failures, failures);
    return failures == 0 ? 0 : 1;
}
