/*
 * external_forces.c: the exchange loop of a CFD-DEM coupling, with the fluid side in C.
 *
 * Eight spheres (d = 1 mm, rho_p = 2500 kg/m^3), far apart, start at rest in a uniform upward
 * flow (U = 0.1 m/s, viscosity mu = 0.05 Pa s, rho_f = 900 kg/m^3). Every coupling interval
 * (10 DEM steps) the "fluid solver" reads positions and velocities from the views, computes
 * Stokes drag 3 pi mu d (u(x) - v) plus buoyancy per particle, hands the forces back in storage
 * order, and the world steps 10 times. The spheres must reach the terminal velocity
 *   v_t = U - (rho_p - rho_f) V g / (3 pi mu d)
 * (relaxation time m / (3 pi mu d) = 2.8 ms; 30 ms are simulated).
 *
 * Build (from the repository root, after `cargo build --release -p tsubu-ffi`):
 *   gcc -std=c11 -Wall -Wextra -Wpedantic -Werror -Iinclude examples-c/external_forces.c \
 *       target/release/libtsubu_ffi.a -lpthread -ldl -lm -o external_forces
 */
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "tsubu.h"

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

enum { N = 8, STEPS_PER_COUPLING = 10, COUPLINGS = 600 };

static const double PI = 3.14159265358979323846;
static const double G = 9.81;       /* m/s^2 */
static const double RADIUS = 0.5e-3; /* m */
static const double RHO_P = 2500.0;  /* kg/m^3 */
static const double MU = 0.05;       /* Pa s */
static const double RHO_F = 900.0;   /* kg/m^3 */
static const double U = 0.1;         /* m/s, upward */

static tsubu_vec3 v3(double x, double y, double z) {
    tsubu_vec3 v = {x, y, z};
    return v;
}

/* The fluid velocity at x: where a CFD code would interpolate its field (uniform here). */
static tsubu_vec3 fluid_velocity(tsubu_vec3 x) {
    (void)x;
    return v3(0.0, 0.0, U);
}

int main(void) {
    tsubu_world_config cfg;
    CHECK(tsubu_world_config_init(&cfg, 5e-6, v3(-0.01, -0.01, -0.01), v3(0.01, 0.01, 0.02),
                                  RADIUS, N));
    cfg.gravity = v3(0.0, 0.0, -G);
    tsubu_world *w = NULL;
    CHECK(tsubu_world_new(&cfg, &w));

    const tsubu_material glass = {5e6, 0.3, RHO_P, 0};
    uint32_t mat;
    CHECK(tsubu_world_add_material(w, &glass, &mat));

    tsubu_particle ps[N];
    for (int k = 0; k < N; k++) {
        ps[k] = tsubu_particle_at(v3(4e-3 * (k % 2), 4e-3 * ((k / 2) % 2), 4e-3 * (k / 4)),
                                  RADIUS, mat);
    }
    uint32_t ids[N];
    CHECK(tsubu_world_add_particles(w, ps, N, ids));

    const double d = 2.0 * RADIUS;
    const double volume = 4.0 / 3.0 * PI * RADIUS * RADIUS * RADIUS;
    const double drag_coeff = 3.0 * PI * MU * d; /* N per m/s */
    const double buoyancy = RHO_F * volume * G;  /* N, upward */
    const double v_terminal = U - (RHO_P - RHO_F) * volume * G / drag_coeff;
    printf("tsubu %s: %d spheres in a uniform upward flow, coupling every %d steps\n",
           tsubu_version(), N, STEPS_PER_COUPLING);

    tsubu_vec3 forces[N];
    for (int c = 0; c < COUPLINGS; c++) {
        /* 1. Read the particle state (views: no copies, valid until the next mutating call). */
        tsubu_vec3_view pos, vel;
        CHECK(tsubu_world_positions(w, &pos));
        CHECK(tsubu_world_velocities(w, &vel));
        if (pos.len != N || vel.len != N) {
            fprintf(stderr, "unexpected particle count %zu\n", pos.len);
            return 1;
        }
        /* 2. The fluid side: drag and buoyancy per particle, in the views' storage order. */
        for (size_t i = 0; i < pos.len; i++) {
            const tsubu_vec3 u = fluid_velocity(pos.ptr[i]);
            forces[i] = v3(drag_coeff * (u.x - vel.ptr[i].x), drag_coeff * (u.y - vel.ptr[i].y),
                           drag_coeff * (u.z - vel.ptr[i].z) + buoyancy);
        }
        /* 3. Hand the forces back (storage order; no torques) and step. */
        CHECK(tsubu_world_set_external_loads(w, forces, NULL, pos.len));
        CHECK(tsubu_world_step(w, STEPS_PER_COUPLING));
        if ((c + 1) % 100 == 0) {
            tsubu_particle_state s;
            double t;
            CHECK(tsubu_world_get_particle(w, ids[0], &s));
            CHECK(tsubu_world_time(w, &t));
            printf("t %.4f s  v_z(id %" PRIu32 ") %.6f m/s\n", t, s.id, s.velocity.z);
        }
    }

    /* Check every particle, looked up by id (storage order may differ from id order). */
    tsubu_particle_state states[N];
    CHECK(tsubu_world_get_particles_by_id(w, ids, N, states));
    double worst = 0.0, mean = 0.0;
    for (int k = 0; k < N; k++) {
        const tsubu_vec3 v = states[k].velocity;
        const double err = fabs(v.z - v_terminal) + fabs(v.x) + fabs(v.y);
        if (err > worst) worst = err;
        mean += v.z / N;
    }
    printf("terminal velocity: simulated %.6f m/s, expected %.6f m/s, worst deviation %.3e m/s\n",
           mean, v_terminal, worst);
    uint64_t hash;
    CHECK(tsubu_world_state_hash(w, &hash));
    printf("state_hash 0x%016" PRIx64 "\n", hash);
    tsubu_world_free(w);
    if (!(worst < 1e-3 * v_terminal)) {
        fprintf(stderr, "FAILED: terminal velocity not reached\n");
        return 1;
    }
    printf("OK\n");
    return 0;
}
