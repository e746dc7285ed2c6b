// Blow-up reports and the recovery policy (src/recovery.c, the FEM's part in src/fem.c) and the memory
// limit (src/world.c). Each test provokes one failure on purpose and checks what the step reports
// (result, kind, particle or element, value in SI units) and, with HSPH_INSTABILITY_RECOVER, that the
// step repairs exactly the offending particles and the world goes on.
#include <check.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/host.h"
#include "hemosph/mesh.h"
#include "hemosph/sources.h"
#include "suites.h"
#include "test_util.h"

#define DX 0.01f
#define STIFFNESS 1000.0f // c = sqrt(k) = 31.6 m/s without the gradient correction

// A 10 x 10 x 10 block of water at rest in a closed box, gradient correction off so that the sound
// speed is exactly sqrt(k).
static hsph_world *block_world(int policy, size_t *out_count)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.rest_density = 1000.0f;
	def.stiffness = STIFFNESS;
	def.viscosity = 0.001f;
	def.gradient_correction = 0;
	def.surface_tension = 0.0f;
	def.on_instability = policy;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.2f;
	hsph_world *w = NULL;
	char error[256];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	for (int a = 0; a < 3; ++a)
		b.max[a] = 0.1f;
	size_t added = 0;
	ck_assert_int_eq(hsph_world_add_block(w, &b, &added), HSPH_OK);
	ck_assert_uint_eq(added, 1000);
	if (out_count)
		*out_count = added;
	return w;
}

static hsph_failure_info failure_of(const hsph_world *w)
{
	hsph_failure_info f;
	memset(&f, 0xab, sizeof f);
	ck_assert_int_eq(hsph_world_get_failure(w, &f, sizeof f), HSPH_OK);
	return f;
}

// Eight particles on one point at the centre of a lattice cell inside the block: each has
// 1 + 7 W(0) / sum W ~ 5 rest densities (spiky kernel at h = 2 dx), while the lattice particles around
// them (0.87 dx away) stay below 2 rest densities, so exactly the eight fail the 3 rho0 check.
#define CLUSTER 8
static void add_cluster(hsph_world *w, uint32_t ids[CLUSTER])
{
	float pos[3 * CLUSTER];
	for (int k = 0; k < CLUSTER; ++k) {
		pos[3 * k + 0] = 5.0f * DX;
		pos[3 * k + 1] = 5.0f * DX;
		pos[3 * k + 2] = 5.0f * DX;
	}
	ck_assert_int_eq(hsph_world_add_particles(w, CLUSTER, pos, NULL, ids), HSPH_OK);
}

static uint32_t add_one(hsph_world *w, float x, float y, float z, float vx)
{
	float p[3] = { x, y, z }, v[3] = { vx, 0.0f, 0.0f };
	uint32_t id = 0;
	ck_assert_int_eq(hsph_world_add_particles(w, 1, p, v, &id), HSPH_OK);
	return id;
}

static int has_id(const hsph_world *w, uint32_t id)
{
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	for (size_t i = 0; i < v.count; ++i)
		if (v.id[i] == id)
			return 1;
	return 0;
}

START_TEST(test_no_failure_before_any)
{
	hsph_world *w = block_world(HSPH_INSTABILITY_STOP, NULL);
	test_step_ok(w, 1e-4);
	hsph_failure_info f = failure_of(w);
	ck_assert_int_eq(f.result, HSPH_OK);
	ck_assert_int_eq(f.kind, HSPH_FAILURE_NONE);
	ck_assert_uint_eq(f.particle_id, UINT32_MAX);
	ck_assert_int_eq(f.mesh_index, -1);
	ck_assert_int_eq(hsph_world_get_failure(NULL, &f, sizeof f), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_get_failure(w, NULL, sizeof f), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_policy_is_validated)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	ck_assert_int_eq(def.on_instability, HSPH_INSTABILITY_STOP);
	ck_assert_uint_eq(def.max_memory_mib, 0);
	def.on_instability = 7;
	hsph_world *w = NULL;
	char error[256] = "";
	ck_assert_int_eq(hsph_world_create(&def, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_ptr_null(w);
	ck_assert_msg(strstr(error, "on_instability = 7") != NULL, "%s", error);
}
END_TEST

// The sound speed is the limit: 0.9 c passes, 1.1 c is reported with the particle, its speed and its
// position, and the particles are left as they were.
START_TEST(test_speed_above_sound_is_reported)
{
	const float c = sqrtf(STIFFNESS);
	hsph_world *w = block_world(HSPH_INSTABILITY_STOP, NULL);
	add_one(w, 0.15f, 0.05f, 0.05f, 0.9f * c);
	test_step_ok(w, 1e-5);
	hsph_world_destroy(w);

	w = block_world(HSPH_INSTABILITY_STOP, NULL);
	uint32_t id = add_one(w, 0.15f, 0.05f, 0.05f, 1.1f * c);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	size_t n = v.count;
	float *before = malloc(3 * n * sizeof *before);
	uint32_t *ids_before = malloc(n * sizeof *ids_before);
	memcpy(before, v.x, n * sizeof *before);
	memcpy(before + n, v.y, n * sizeof *before);
	memcpy(before + 2 * n, v.z, n * sizeof *before);
	memcpy(ids_before, v.id, n * sizeof *ids_before);

	ck_assert_int_eq(hsph_world_step(w, 1e-5), HSPH_ERROR_UNSTABLE);
	hsph_failure_info f = failure_of(w);
	ck_assert_int_eq(f.result, HSPH_ERROR_UNSTABLE);
	ck_assert_int_eq(f.kind, HSPH_FAILURE_SPEED);
	ck_assert_uint_eq(f.particle_id, id);
	ck_assert_uint_eq(f.count, 1);
	ck_assert_int_eq(f.recovered, 0);
	ck_assert_msg(fabsf(f.value - 1.1f * c) < 1e-3f, "speed %g m/s, expected %g", f.value, 1.1f * c);
	ck_assert(fabsf(f.position[0] - 0.15f) < 1e-6f && fabsf(f.position[1] - 0.05f) < 1e-6f);
	char expect[64];
	snprintf(expect, sizeof expect, "particle id %u", id);
	ck_assert_msg(strstr(hsph_world_last_error(w), expect) != NULL, "%s", hsph_world_last_error(w));
	ck_assert(strstr(hsph_world_last_error(w), "sound speed") != NULL);

	// Same set, same positions (the arrays are sorted by cell: compare particle by particle by id).
	hsph_world_get_particles(w, &v, sizeof v);
	ck_assert_uint_eq(v.count, n);
	for (size_t i = 0; i < n; ++i) {
		size_t j = 0;
		while (j < n && ids_before[j] != v.id[i])
			++j;
		ck_assert_uint_lt(j, n);
		ck_assert(v.x[i] == before[j] && v.y[i] == before[n + j] && v.z[i] == before[2 * n + j]);
	}
	free(before);
	free(ids_before);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_dense_cluster_is_reported)
{
	hsph_world *w = block_world(HSPH_INSTABILITY_STOP, NULL);
	uint32_t ids[CLUSTER];
	add_cluster(w, ids);
	ck_assert_int_eq(hsph_world_step(w, 1e-5), HSPH_ERROR_UNSTABLE);
	hsph_failure_info f = failure_of(w);
	ck_assert_int_eq(f.kind, HSPH_FAILURE_DENSITY);
	ck_assert_uint_eq(f.count, CLUSTER);
	ck_assert_msg(f.value > 3.0f * 1000.0f, "density %g kg/m^3", f.value);
	int in_cluster = 0;
	for (int k = 0; k < CLUSTER; ++k)
		in_cluster |= f.particle_id == ids[k];
	ck_assert(in_cluster);
	ck_assert(strstr(hsph_world_last_error(w), "density far above rest") != NULL);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_recover_removes_the_cluster_and_goes_on)
{
	size_t n0 = 0;
	hsph_world *w = block_world(HSPH_INSTABILITY_RECOVER, &n0);
	uint32_t ids[CLUSTER];
	add_cluster(w, ids);
	test_step_ok(w, 1e-5);
	hsph_step_stats st;
	hsph_world_get_step_stats(w, &st, sizeof st);
	ck_assert_uint_eq(st.recovered_removed, CLUSTER);
	ck_assert_uint_eq(st.recovered_clamped, 0);
	for (int k = 0; k < CLUSTER; ++k)
		ck_assert(!has_id(w, ids[k]));
	hsph_failure_info f = failure_of(w);
	ck_assert_int_eq(f.kind, HSPH_FAILURE_DENSITY);
	ck_assert_int_eq(f.recovered, 1);
	// The ledger adds up: initial = present + removed as unstable.
	hsph_volume_stats vs;
	ck_assert_int_eq(hsph_world_get_volume_stats(w, HSPH_ALL_PHASES, &vs, sizeof vs), HSPH_OK);
	ck_assert_uint_eq(vs.initial_particles, n0 + CLUSTER);
	ck_assert_uint_eq(vs.unstable_particles, CLUSTER);
	ck_assert_uint_eq(vs.present_particles, n0);
	hsph_world_info info;
	hsph_world_get_info(w, &info, sizeof info);
	ck_assert_uint_eq(info.recovered_particles, CLUSTER);
	// The next steps are clean.
	for (int s = 0; s < 20; ++s)
		test_step_ok(w, HSPH_DT_AUTO);
	hsph_world_get_step_stats(w, &st, sizeof st);
	ck_assert_uint_eq(st.recovered_removed, 0);
	ck_assert_uint_eq(st.particles, n0);
	hsph_world_destroy(w);
}
END_TEST

START_TEST(test_recover_clamps_a_fast_particle)
{
	const float c = sqrtf(STIFFNESS);
	hsph_world *w = block_world(HSPH_INSTABILITY_RECOVER, NULL);
	uint32_t id = add_one(w, 0.15f, 0.05f, 0.05f, 1.5f * c);
	test_step_ok(w, 1e-5);
	hsph_step_stats st;
	hsph_world_get_step_stats(w, &st, sizeof st);
	ck_assert_uint_eq(st.recovered_clamped, 1);
	ck_assert_uint_eq(st.recovered_removed, 0);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	for (size_t i = 0; i < v.count; ++i)
		if (v.id[i] == id) {
			// Clamped to c / 2; one step of 10 us in free flight under gravity changes it by 1e-4 m/s.
			float speed = sqrtf(v.vx[i] * v.vx[i] + v.vy[i] * v.vy[i] + v.vz[i] * v.vz[i]);
			ck_assert_msg(fabsf(speed - 0.5f * c) < 1e-2f, "speed %g m/s after the clamp", speed);
		}
	ck_assert(has_id(w, id));
	hsph_world_destroy(w);
}
END_TEST

// A fixed step 20 times the CFL limit (0.4 h / c = 0.25 ms): the tries of a step blow up again, and the
// recovery gives up after RECOVERY_MAX_ATTEMPTS with a message that names the cause once (measured:
// after 5 steps and 294 removed particles; at 0.02 s steps it instead removes all but one particle).
START_TEST(test_recovery_gives_up_on_a_hopeless_step)
{
	hsph_world *w = block_world(HSPH_INSTABILITY_RECOVER, NULL);
	hsph_result r = HSPH_OK;
	for (int s = 0; s < 50 && r == HSPH_OK; ++s)
		r = hsph_world_step(w, 0.005);
	ck_assert_int_eq(r, HSPH_ERROR_UNSTABLE);
	const char *msg = hsph_world_last_error(w);
	const char *first = strstr(msg, "recovery gave up after 3 tries");
	ck_assert_msg(first != NULL, "%s", msg);
	ck_assert_msg(strstr(first + 1, "recovery gave up") == NULL, "the cause is quoted more than once: %s", msg);
	ck_assert_msg(strstr(msg, "particle id") != NULL, "%s", msg);
	hsph_failure_info f = failure_of(w);
	ck_assert_int_eq(f.recovered, 0);
	ck_assert_int_ne(f.kind, HSPH_FAILURE_NONE);
	hsph_world_destroy(w);
}
END_TEST

// A host acceleration field that hands one particle a NaN.
static void nan_field(const hsph_field_batch *b, void *user)
{
	uint32_t victim = *(const uint32_t *)user;
	for (size_t i = 0; i < b->count; ++i)
		if (b->id[i] == victim)
			b->ax[i] = NAN;
}

START_TEST(test_nan_from_the_host_is_named_or_removed)
{
	for (int policy = HSPH_INSTABILITY_STOP; policy <= HSPH_INSTABILITY_RECOVER; ++policy) {
		hsph_world *w = block_world(policy, NULL);
		uint32_t victim = 123;
		ck_assert_int_eq(hsph_world_set_acceleration_field(w, nan_field, &victim), HSPH_OK);
		hsph_result r = hsph_world_step(w, 1e-5);
		hsph_failure_info f = failure_of(w);
		ck_assert_int_eq(f.kind, HSPH_FAILURE_NONFINITE);
		ck_assert_uint_eq(f.particle_id, victim);
		if (policy == HSPH_INSTABILITY_STOP) {
			ck_assert_int_eq(r, HSPH_ERROR_UNSTABLE);
			ck_assert(strstr(hsph_world_last_error(w), "non-finite acceleration") != NULL);
			ck_assert(has_id(w, victim));
		} else {
			ck_assert_int_eq(r, HSPH_OK);
			ck_assert(!has_id(w, victim));
			hsph_step_stats st;
			hsph_world_get_step_stats(w, &st, sizeof st);
			ck_assert_uint_eq(st.recovered_removed, 1);
		}
		hsph_world_destroy(w);
	}
}
END_TEST

// One cube of 6 tetrahedra, 1 cm, no fluid; a node force that drives its corner (0,0,0) through the
// opposite faces in one step.
static hsph_world *crushed_cube(int policy, hsph_mesh_id *out_id, float *corner_before)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.on_instability = policy;
	def.gravity[1] = 0.0f;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	hsph_box_mesh_params bp = { { 0.04f, 0.04f, 0.04f }, { 0.05f, 0.05f, 0.05f }, { 1, 1, 1 } };
	hsph_mesh_data data;
	char error[256];
	ck_assert_msg(hsph_mesh_generate_box(&bp, &data, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.node_count = data.node_count;
	md.nodes = data.nodes;
	md.tet_count = data.tet_count;
	md.tets = data.tets;
	ck_assert_msg(hsph_world_add_mesh(w, &md, out_id) == HSPH_OK, "%s", hsph_world_last_error(w));
	uint32_t corner = UINT32_MAX;
	for (uint32_t i = 0; i < data.node_count; ++i)
		if (data.nodes[3 * i] == 0.04f && data.nodes[3 * i + 1] == 0.04f && data.nodes[3 * i + 2] == 0.04f)
			corner = i;
	ck_assert_uint_ne(corner, UINT32_MAX);
	memcpy(corner_before, data.nodes + 3 * corner, 3 * sizeof *corner_before);
	hsph_mesh_data_free(&data);
	// 100 N on a node of ~0.13 g for 1 ms: metres of travel against centimetres of cube.
	float push[3] = { 100.0f, 100.0f, 100.0f };
	ck_assert_int_eq(hsph_mesh_add_node_forces(w, *out_id, 1, &corner, push), HSPH_OK);
	return w;
}

START_TEST(test_inverted_element_is_reported_or_held)
{
	for (int policy = HSPH_INSTABILITY_STOP; policy <= HSPH_INSTABILITY_RECOVER; ++policy) {
		hsph_mesh_id id;
		float corner[3];
		hsph_world *w = crushed_cube(policy, &id, corner);
		hsph_result r = hsph_world_step(w, 1e-3);
		hsph_failure_info f = failure_of(w);
		ck_assert_int_eq(f.kind, HSPH_FAILURE_INVERTED_ELEMENT);
		ck_assert_int_eq(f.mesh_index, 0);
		ck_assert_uint_lt(f.element, 6);
		ck_assert_uint_ge(f.count, 1);
		ck_assert_msg(f.value <= 0.0f, "signed volume %g m^3 of an inverted element", f.value);
		ck_assert(strstr(hsph_world_last_error(w), "inverts") != NULL);
		if (policy == HSPH_INSTABILITY_STOP) {
			ck_assert_int_eq(r, HSPH_ERROR_UNSTABLE);
		} else {
			ck_assert_int_eq(r, HSPH_OK);
			ck_assert_int_eq(f.recovered, 1);
			hsph_step_stats st;
			hsph_world_get_step_stats(w, &st, sizeof st);
			ck_assert_uint_eq(st.recovered_meshes, 1);
			// Held at its pose, at rest: every node where it was, velocity zero.
			hsph_mesh_view v;
			ck_assert_int_eq(hsph_mesh_get_view(w, id, &v, sizeof v), HSPH_OK);
			for (size_t k = 0; k < 3 * v.node_count; ++k) {
				ck_assert(v.positions[k] == v.rest_positions[k]);
				ck_assert(v.velocities[k] == 0.0f);
			}
			// Without the push the next step is an ordinary one.
			test_step_ok(w, 1e-3);
			hsph_world_get_step_stats(w, &st, sizeof st);
			ck_assert_uint_eq(st.recovered_meshes, 0);
		}
		hsph_world_destroy(w);
	}
}
END_TEST

START_TEST(test_memory_limit)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.max_memory_mib = 1;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.5f;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	for (int a = 0; a < 3; ++a)
		b.max[a] = 0.1f; // 1000 particles
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	hsph_world_info info;
	hsph_world_get_info(w, &info, sizeof info);
	// Between 100 and 600 bytes a particle (arrays plus lists), well under the MiB.
	ck_assert_msg(info.memory_bytes > 100u * 1000u && info.memory_bytes < (1u << 20), "%llu bytes",
	              (unsigned long long)info.memory_bytes);
	// 8000 more particles: over a MiB at 100 bytes each already.
	b.min[0] = 0.2f;
	b.max[0] = 0.4f;
	b.max[1] = 0.2f;
	b.max[2] = 0.2f;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_ERROR_LIMIT);
	ck_assert_msg(strstr(hsph_world_last_error(w), "max_memory_mib = 1") != NULL, "%s", hsph_world_last_error(w));
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	ck_assert_uint_eq(v.count, 1000);
	test_step_ok(w, 1e-4);
	hsph_world_destroy(w);
}
END_TEST

Suite *recovery_suite(void)
{
	Suite *s = suite_create("recovery");
	TCase *tc = tcase_create("core");
	tcase_set_timeout(tc, 60);
	tcase_add_test(tc, test_no_failure_before_any);
	tcase_add_test(tc, test_policy_is_validated);
	tcase_add_test(tc, test_speed_above_sound_is_reported);
	tcase_add_test(tc, test_dense_cluster_is_reported);
	tcase_add_test(tc, test_recover_removes_the_cluster_and_goes_on);
	tcase_add_test(tc, test_recover_clamps_a_fast_particle);
	tcase_add_test(tc, test_recovery_gives_up_on_a_hopeless_step);
	tcase_add_test(tc, test_nan_from_the_host_is_named_or_removed);
	tcase_add_test(tc, test_inverted_element_is_reported_or_held);
	tcase_add_test(tc, test_memory_limit);
	suite_add_tcase(s, tc);
	return s;
}
