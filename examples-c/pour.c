/*
 * pour.c: 150 spheres poured into a 20 mm box; prints the kinetic energy every 2000 steps and
 * the final state hash.
 *
 * The scene (mirrored exactly by ffi/tests/c_examples.rs, which checks that the Rust API gives
 * the same hash):
 *   box: floor z = 0 and four side planes x = 0, x = 20 mm, y = 0, y = 20 mm (rigid material)
 *   domain (-2, -2, -2) mm .. (22, 22, 60) mm, dt = 1e-5 s, gravity (0, 0, -9.81)
 *   spheres r = 1 mm, E = 5 MPa, nu = 0.3, rho = 2500 kg/m^3; default pair e = 0.5, mu = 0.5
 *   a 5 x 5 x 6 lattice of 3.5 mm from (3, 3, 5) mm, jittered by k-dependent multiples of
 *   10 um in x and y (k = particle number) so that the pile is not a perfect stack
 *   20000 steps (0.2 s)
 *
 * Build (from the repository root, after `cargo build --release -p tsubu-ffi`):
 *   gcc -std=c11 -Wall -Wextra -Wpedantic -Werror -Iinclude examples-c/pour.c \
 *       target/release/libtsubu_ffi.a -lpthread -ldl -lm -o pour
 */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>

#include "tsubu.h"

/* Abort with the code's message and the call's detail on any failure. */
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

enum { NX = 5, NY = 5, NZ = 6, N = NX * NY * NZ, STEPS = 20000, INTERVAL = 2000 };

static tsubu_vec3 v3(double x, double y, double z) {
    tsubu_vec3 v = {x, y, z};
    return v;
}

/* Kinetic energy (translational + rotational) from the views, without copies. */
static double kinetic_from_views(const tsubu_world *w) {
    tsubu_vec3_view vel, omega;
    tsubu_f64_view mass, radius;
    CHECK(tsubu_world_velocities(w, &vel));
    CHECK(tsubu_world_angular_velocities(w, &omega));
    CHECK(tsubu_world_masses(w, &mass));
    CHECK(tsubu_world_radii(w, &radius));
    double ke = 0.0;
    for (size_t i = 0; i < vel.len; i++) {
        const tsubu_vec3 v = vel.ptr[i];
        const tsubu_vec3 o = omega.ptr[i];
        const double inertia = 0.4 * mass.ptr[i] * radius.ptr[i] * radius.ptr[i];
        ke += 0.5 * mass.ptr[i] * (v.x * v.x + v.y * v.y + v.z * v.z);
        ke += 0.5 * inertia * (o.x * o.x + o.y * o.y + o.z * o.z);
    }
    return ke;
}

int main(void) {
    const double L = 0.02, r = 1e-3;
    tsubu_world_config cfg;
    CHECK(tsubu_world_config_init(&cfg, 1e-5, v3(-0.002, -0.002, -0.002),
                                  v3(L + 0.002, L + 0.002, 0.06), r, N));

    tsubu_world *w = NULL;
    CHECK(tsubu_world_new(&cfg, &w));

    const tsubu_material glass = {5e6, 0.3, 2500.0, 0};
    const tsubu_material steel = {0.0, 0.25, 0.0, 1}; /* rigid: E and density ignored */
    uint32_t mg, mw;
    CHECK(tsubu_world_add_material(w, &glass, &mg));
    CHECK(tsubu_world_add_material(w, &steel, &mw));

    const tsubu_wall walls[5] = {
        tsubu_wall_plane(v3(0, 0, 0), v3(0, 0, 1), mw),
        tsubu_wall_plane(v3(0, 0, 0), v3(1, 0, 0), mw),
        tsubu_wall_plane(v3(L, 0, 0), v3(-1, 0, 0), mw),
        tsubu_wall_plane(v3(0, 0, 0), v3(0, 1, 0), mw),
        tsubu_wall_plane(v3(0, L, 0), v3(0, -1, 0), mw),
    };
    for (int k = 0; k < 5; k++) {
        uint32_t index;
        CHECK(tsubu_world_add_wall(w, &walls[k], &index));
    }

    static tsubu_particle ps[N];
    int k = 0;
    for (int l = 0; l < NZ; l++) {
        for (int j = 0; j < NY; j++) {
            for (int i = 0; i < NX; i++, k++) {
                const double jx = 1e-5 * (double)((k * 7) % 11 - 5);
                const double jy = 1e-5 * (double)((k * 3) % 7 - 3);
                ps[k] = tsubu_particle_at(v3(3e-3 + 3.5e-3 * (double)i + jx,
                                             3e-3 + 3.5e-3 * (double)j + jy,
                                             5e-3 + 3.5e-3 * (double)l),
                                          r, mg);
            }
        }
    }
    static uint32_t ids[N];
    CHECK(tsubu_world_add_particles(w, ps, N, ids));

    double rayleigh, collision;
    CHECK(tsubu_world_critical_steps(w, &rayleigh, &collision));
    printf("tsubu %s: pour of %d spheres into a 20 mm box (dt = 1e-5 s = %.1f%% of Rayleigh)\n",
           tsubu_version(), N, 100.0 * 1e-5 / rayleigh);

    for (int s = 0; s < STEPS; s += INTERVAL) {
        CHECK(tsubu_world_step(w, INTERVAL));
        uint64_t steps;
        double t;
        tsubu_energy e;
        CHECK(tsubu_world_step_count(w, &steps));
        CHECK(tsubu_world_time(w, &t));
        CHECK(tsubu_world_energy(w, &e));
        printf("step %6" PRIu64 "  t %.3f s  kinetic %.6e J  (engine %.6e J)\n", steps, t,
               kinetic_from_views(w), e.kinetic_translational + e.kinetic_rotational);
    }

    uint64_t pairs, wall_contacts, hash;
    size_t count;
    CHECK(tsubu_world_contact_counts(w, &pairs, &wall_contacts));
    CHECK(tsubu_world_particle_count(w, &count));
    CHECK(tsubu_world_state_hash(w, &hash));

    /* The highest sphere, found by id through the views (storage order is not id order). */
    tsubu_vec3_view pos;
    tsubu_u32_view view_ids;
    CHECK(tsubu_world_positions(w, &pos));
    CHECK(tsubu_world_ids(w, &view_ids));
    size_t top = 0;
    for (size_t i = 1; i < pos.len; i++) {
        if (pos.ptr[i].z > pos.ptr[top].z) top = i;
    }
    printf("particles %zu  contacts %" PRIu64 "  wall contacts %" PRIu64
           "  top: id %" PRIu32 " at z = %.3f mm\n",
           count, pairs, wall_contacts, view_ids.ptr[top], 1e3 * pos.ptr[top].z);
    printf("state_hash 0x%016" PRIx64 "\n", hash);

    tsubu_world_free(w);
    return 0;
}
