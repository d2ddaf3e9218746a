// include/tsubu.h as C++17 (built by ffi/tests/c_abi.rs with -std=c++17 -Wall -Wextra -Wpedantic
// -Werror): extern "C" linkage, the enums have uint32_t underlying types, a world steps.
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <type_traits>
#include <vector>

#include "tsubu.h"

static_assert(std::is_same<std::underlying_type<tsubu_result>::type, uint32_t>::value,
              "tsubu_result is a uint32_t enum");
static_assert(sizeof(tsubu_vec3) == 3 * sizeof(double), "tsubu_vec3 is three doubles");
static_assert(std::is_standard_layout<tsubu_world_config>::value, "plain C struct");
static_assert(std::is_trivially_copyable<tsubu_particle_state>::value, "plain C struct");

namespace {
struct World {  // the RAII wrapper a C++ user would write
    tsubu_world *w = nullptr;
    ~World() { tsubu_world_free(w); }
};
}  // namespace

int main() {
    if (std::strcmp(tsubu_version(), TSUBU_VERSION_STRING) != 0) return 1;
    tsubu_world_config cfg;
    if (tsubu_world_config_init(&cfg, 1e-5, tsubu_vec3{0, 0, 0}, tsubu_vec3{0.1, 0.1, 0.1}, 1e-3,
                                8) != TSUBU_RESULT_OK)
        return 2;
    World world;
    if (tsubu_world_new(&cfg, &world.w) != TSUBU_RESULT_OK) return 3;
    tsubu_material glass{5e6, 0.3, 2500.0, 0};
    uint32_t mat = 0;
    if (tsubu_world_add_material(world.w, &glass, &mat) != TSUBU_RESULT_OK) return 4;
    std::vector<tsubu_particle> ps;
    for (int k = 0; k < 4; k++)
        ps.push_back(tsubu_particle_at(tsubu_vec3{0.02 + 0.01 * k, 0.05, 0.05}, 1e-3, mat));
    std::vector<uint32_t> ids(ps.size());
    if (tsubu_world_add_particles(world.w, ps.data(), ps.size(), ids.data()) != TSUBU_RESULT_OK)
        return 5;
    if (tsubu_world_step(world.w, 100) != TSUBU_RESULT_OK) return 6;
    tsubu_vec3_view pos{};
    if (tsubu_world_positions(world.w, &pos) != TSUBU_RESULT_OK || pos.len != 4) return 7;
    tsubu_result r = tsubu_world_get_particle(world.w, 999, nullptr);
    if (r != TSUBU_RESULT_NULL_ARGUMENT) return 8;
    tsubu_particle_state s{};
    r = tsubu_world_get_particle(world.w, 999, &s);
    if (r != TSUBU_RESULT_BAD_ID) return 9;
    char detail[256];
    if (tsubu_world_last_error(world.w, detail, sizeof detail) != TSUBU_RESULT_OK) return 10;
    if (std::strstr(detail, "999") == nullptr) return 11;
    std::printf("c++17: ok (%s)\n", detail);
    return 0;
}
