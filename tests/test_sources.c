// Sources and sinks (src/sources.c): emitter rates against the configured volume rate, spacing of
// emitted particles, the suction tool's rate limit, the volume bookkeeping, outlets, a second liquid
// emitted into blood, the error paths and determinism across thread counts.
#include <check.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/sources.h"
#include "suites.h"
#include "test_util.h"
#include "world/world.h"

#define PI 3.14159265358979323846
#define DX 0.004f // m; h = 8 mm: a few thousand particles at most, so each test runs in seconds

static hsph_world *make_world(float gravity_y, const float domain_max[3], int threads)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.surface_tension = 0.0f;
	def.gravity[1] = gravity_y;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = domain_max[a];
	def.num_threads = threads;
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

static uint32_t add_saline(hsph_world *w)
{
	hsph_phase_def p;
	hsph_phase_def_init(&p, sizeof p);
	p.name = "saline";
	uint32_t index = 0;
	ck_assert_msg(hsph_world_add_phase(w, &p, &index) == HSPH_OK, "%s", hsph_world_last_error(w));
	return index;
}

static size_t add_block(hsph_world *w, const float min[3], const float max[3], uint32_t phase)
{
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	memcpy(b.min, min, sizeof b.min);
	memcpy(b.max, max, sizeof b.max);
	b.phase = phase;
	size_t added = 0;
	ck_assert_msg(hsph_world_add_block(w, &b, &added) == HSPH_OK, "%s", hsph_world_last_error(w));
	return added;
}

// A disc pointing down from y, radius 2.5 spacings (21 lattice sites).
static hsph_emitter_def emitter_def(float x, float y, float z, float rate)
{
	hsph_emitter_def e;
	hsph_emitter_def_init(&e, sizeof e);
	e.name = "test";
	e.center[0] = x, e.center[1] = y, e.center[2] = z;
	e.direction[0] = 0.0f, e.direction[1] = -1.0f, e.direction[2] = 0.0f;
	e.radius = 2.5f * DX;
	e.rate = rate;
	return e;
}

static hsph_emitter_id add_emitter(hsph_world *w, const hsph_emitter_def *e)
{
	hsph_emitter_id id = { 0, 0 };
	ck_assert_msg(hsph_world_add_emitter(w, e, &id) == HSPH_OK, "%s", hsph_world_last_error(w));
	return id;
}

static hsph_outlet_id add_floor_outlet(hsph_world *w, float top)
{
	hsph_outlet_def o;
	hsph_outlet_def_init(&o, sizeof o);
	o.name = "floor";
	o.min[0] = o.min[1] = o.min[2] = -1.0f;
	o.max[0] = o.max[2] = 1.0f;
	o.max[1] = top;
	hsph_outlet_id id = { 0, 0 };
	ck_assert_msg(hsph_world_add_outlet(w, &o, &id) == HSPH_OK, "%s", hsph_world_last_error(w));
	return id;
}

static double lattice_volume(const hsph_world *w)
{
	hsph_volume_stats v;
	ck_assert_int_eq(hsph_world_get_volume_stats(w, HSPH_ALL_PHASES, &v, sizeof v), HSPH_OK);
	return v.particle_volume;
}

static void advance_to(hsph_world *w, double t)
{
	while (hsph_world_time(w) < t) {
		hsph_result r = hsph_world_step_toward(w, t);
		ck_assert_msg(r == HSPH_OK, "step failed: %s", hsph_world_last_error(w));
	}
}

// Particles that entered through emitters so far, counted independently of the emitter's counter:
// the particles present plus those the outlets took, less the blocks the test added.
static uint64_t entered(const hsph_world *w, hsph_outlet_id outlet, size_t initial)
{
	hsph_particle_view view;
	hsph_world_get_particles(w, &view, sizeof view);
	hsph_sink_stats o;
	ck_assert_int_eq(hsph_outlet_get_stats(w, outlet, HSPH_ALL_PHASES, &o, sizeof o), HSPH_OK);
	return view.count + o.removed_particles - initial;
}

// A fixed-rate bleed falling under gravity onto an outlet: over 1 s the emitted volume is the
// configured rate times the time, within 5 %.
START_TEST(test_emitter_fixed_rate)
{
	const float box[3] = { 0.06f, 0.12f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 1);
	const float rate = 1e-4f; // m^3/s = 100 ml/s
	hsph_emitter_def e = emitter_def(0.03f, 0.1f, 0.03f, rate);
	e.start_time = 0.1;
	hsph_emitter_id id = add_emitter(w, &e);
	hsph_outlet_id out = add_floor_outlet(w, 0.02f);
	const double t_end = test_run_time(1.1, 0.5);
	advance_to(w, t_end);
	double expected = rate * (t_end - e.start_time);
	double measured = (double)entered(w, out, 0) * lattice_volume(w);
	hsph_emitter_stats st;
	ck_assert_int_eq(hsph_emitter_get_stats(w, id, &st, sizeof st), HSPH_OK);
	printf("emitter fixed rate: %.4g m^3 emitted over %.2f s, expected %.4g m^3 (%+.2f %%); %u sites, "
	       "layer %.3g m^3, exit speed %.3f m/s, %llu sites blocked\n",
	       measured, t_end - e.start_time, expected, 100.0 * (measured / expected - 1.0), st.layer_sites,
	       st.layer_volume, st.speed, (unsigned long long)st.blocked_sites);
	ck_assert_uint_eq(st.layer_sites, 21); // i^2 + j^2 <= 6.25
	ck_assert_uint_eq(st.emitted_particles * 1u, (uint64_t)(measured / lattice_volume(w) + 0.5));
	ck_assert_msg(fabs(measured / expected - 1.0) < 0.05, "emitted %.4g m^3, expected %.4g m^3", measured, expected);
	// The jet falls freely away from the disc: no site was ever blocked, no volume given up.
	ck_assert(st.dropped_volume == 0.0 && st.blocked_sites == 0);
	hsph_world_destroy(w);
}
END_TEST

// The same bleed with a heart beat (120 beats/min, peak systolic 3 x diastolic): over two whole
// cycles the emitted volume is the mean rate times the time within 5 %, and the rate at the top of
// systole is 3 x that of diastole.
START_TEST(test_emitter_pulsatile_rate)
{
	const float box[3] = { 0.06f, 0.12f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 1);
	const float rate = 1e-4f;
	hsph_emitter_def e = emitter_def(0.03f, 0.1f, 0.03f, rate);
	e.waveform = HSPH_WAVEFORM_PULSATILE;
	e.heart_rate = 120.0f; // a cycle of 0.5 s
	e.systolic_ratio = 3.0f;
	hsph_emitter_id id = add_emitter(w, &e);
	hsph_outlet_id out = add_floor_outlet(w, 0.02f);
	const double period = 0.5, cycles = test_run_time(2.0, 1.0);
	double peak = 0.0, base = INFINITY;
	while (hsph_world_time(w) < cycles * period) {
		ck_assert_msg(hsph_world_step_toward(w, cycles * period) == HSPH_OK, "%s", hsph_world_last_error(w));
		hsph_emitter_stats st;
		hsph_emitter_get_stats(w, id, &st, sizeof st);
		peak = st.rate > peak ? st.rate : peak;
		base = st.rate < base ? st.rate : base;
	}
	double expected = rate * cycles * period;
	double measured = (double)entered(w, out, 0) * lattice_volume(w);
	printf("emitter pulsatile: %.4g m^3 over %.0f cycles, expected %.4g m^3 (%+.2f %%); peak / base rate %.4f\n",
	       measured, cycles, expected, 100.0 * (measured / expected - 1.0), peak / base);
	ck_assert_msg(fabs(measured / expected - 1.0) < 0.05, "emitted %.4g m^3, expected %.4g m^3", measured, expected);
	// The steps sample the half sine near its top: within 1 % of the configured ratio.
	ck_assert_msg(fabs(peak / base - 3.0) < 0.03, "peak / base = %g", peak / base);
	// A mean of 1e-4 m^3/s: base = 1e-4 / (1 + 2 x 2/(3 pi)) = 7.02e-5 m^3/s.
	ck_assert_msg(fabs(base / (rate / (1.0 + 4.0 / (3.0 * PI))) - 1.0) < 1e-3, "base %g", base);
	hsph_world_destroy(w);
}
END_TEST

// Emission between start_time = 0.05 s and stop_time = 0.3 s only: nothing before, nothing after the
// last step that straddles the stop, and rate x 0.25 s in between within 5 %.
START_TEST(test_emitter_start_stop)
{
	const float box[3] = { 0.06f, 0.12f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 1);
	const float rate = 1e-4f;
	hsph_emitter_def e = emitter_def(0.03f, 0.1f, 0.03f, rate);
	e.start_time = 0.05;
	e.stop_time = 0.3;
	hsph_emitter_id id = add_emitter(w, &e);
	hsph_outlet_id out = add_floor_outlet(w, 0.02f);
	advance_to(w, 0.05);
	ck_assert_uint_eq(entered(w, out, 0), 0);
	advance_to(w, 0.3);
	uint64_t at_stop = entered(w, out, 0);
	advance_to(w, 0.4);
	ck_assert_uint_eq(entered(w, out, 0), at_stop);
	hsph_emitter_stats st;
	hsph_emitter_get_stats(w, id, &st, sizeof st);
	double measured = (double)at_stop * lattice_volume(w), expected = rate * 0.25;
	printf("emitter start/stop: %.4g m^3 in [0.05, 0.3] s, expected %.4g m^3 (%+.2f %%), %.3g m^3 still owed\n", measured,
	       expected, 100.0 * (measured / expected - 1.0), st.owed_volume);
	ck_assert_msg(fabs(measured / expected - 1.0) < 0.05, "emitted %.4g m^3, expected %.4g m^3", measured, expected);
	ck_assert(st.rate == 0.0);
	hsph_world_destroy(w);
}
END_TEST

// A world capped at 100 particles: the emitter places whole layers of 21 while they fit (4 layers,
// 84 particles) and then owes the rest, capped at two layers; the steps go on without error.
START_TEST(test_emitter_at_particle_limit)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.surface_tension = 0.0f;
	def.domain_max[0] = def.domain_max[2] = 0.06f;
	def.domain_max[1] = 0.12f;
	def.max_particles = 100;
	def.num_threads = 1;
	def.gravity[1] = 0.0f; // the jet coasts at 0.37 m/s and stays clear of the floor
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_emitter_def e = emitter_def(0.03f, 0.1f, 0.03f, 1e-4f);
	hsph_emitter_id id = add_emitter(w, &e);
	advance_to(w, 0.12); // 11 layers due
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	hsph_emitter_stats st;
	hsph_emitter_get_stats(w, id, &st, sizeof st);
	ck_assert_uint_eq(v.count, 84);
	ck_assert_uint_eq(st.emitted_particles, 84);
	ck_assert(st.owed_volume <= 2.0 * st.layer_volume && st.dropped_volume > 0.0);
	ck_assert_str_eq(hsph_world_last_error(w), "");
	hsph_world_destroy(w);
}
END_TEST

// Smallest distance from particle i to any other, m.
static float nearest_distance(const hsph_particle_view *v, size_t i)
{
	float best = INFINITY;
	for (size_t j = 0; j < v->count; ++j) {
		if (j == i)
			continue;
		float dx = v->x[j] - v->x[i], dy = v->y[j] - v->y[i], dz = v->z[j] - v->z[i];
		float d2 = dx * dx + dy * dy + dz * dz;
		best = d2 < best ? d2 : best;
	}
	return sqrtf(best);
}

// Two overlapping irrigation discs just above a pool, one of them dipping into it: no particle is
// ever emitted closer than 0.5 dx to another, new or old.
START_TEST(test_emitted_spacing)
{
	const float box[3] = { 0.06f, 0.06f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 1);
	uint32_t saline = add_saline(w);
	const float pool_min[3] = { 0.0f, 0.0f, 0.0f }, pool_max[3] = { 0.06f, 0.02f, 0.06f };
	size_t initial = add_block(w, pool_min, pool_max, 0);
	hsph_emitter_def a = emitter_def(0.03f, 0.021f, 0.03f, 5e-5f); // its rim sits on the pool surface
	a.phase = saline;
	hsph_emitter_def b = emitter_def(0.033f, 0.0225f, 0.031f, 5e-5f);
	add_emitter(w, &a);
	add_emitter(w, &b);
	const double t_end = test_run_time(0.4, 0.15);
	uint32_t next_id = (uint32_t)initial;
	float worst = INFINITY;
	size_t checked = 0;
	while (hsph_world_time(w) < t_end) {
		ck_assert_msg(hsph_world_step_toward(w, t_end) == HSPH_OK, "%s", hsph_world_last_error(w));
		hsph_particle_view v;
		hsph_world_get_particles(w, &v, sizeof v);
		uint32_t top = next_id;
		for (size_t i = 0; i < v.count; ++i) {
			if (v.id[i] < next_id)
				continue;
			float d = nearest_distance(&v, i);
			worst = d < worst ? d : worst;
			++checked;
			top = v.id[i] + 1 > top ? v.id[i] + 1 : top;
		}
		next_id = top;
	}
	printf("emitted spacing: %zu new particles, nearest neighbour at emission >= %.3f dx\n", checked, worst / DX);
	ck_assert_msg(checked > 100, "only %zu particles emitted", checked);
	ck_assert_msg(worst >= 0.5f * DX, "a particle was emitted %g dx from another", worst / DX);
	hsph_world_destroy(w);
}
END_TEST

static hsph_suction_id add_tool(hsph_world *w, float x, float y, float z, float radius, float max_rate)
{
	hsph_suction_def s;
	hsph_suction_def_init(&s, sizeof s);
	s.name = "tip";
	s.position[0] = x, s.position[1] = y, s.position[2] = z;
	s.radius = radius;
	s.max_rate = max_rate;
	hsph_suction_id id = { 0, 0 };
	ck_assert_msg(hsph_world_add_suction(w, &s, &id) == HSPH_OK, "%s", hsph_world_last_error(w));
	return id;
}

// A suction tip dipped into a pool, sweeping through it: no step removes more than max_rate dt plus
// the one particle of carry-over, the total never exceeds max_rate t, and the tool is not idle (it
// takes most of what it may). The fluid pulls the tip down into the pool.
START_TEST(test_suction_rate_limit)
{
	const float box[3] = { 0.06f, 0.06f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 1);
	const float pool_min[3] = { 0.0f, 0.0f, 0.0f }, pool_max[3] = { 0.06f, 0.024f, 0.06f };
	add_block(w, pool_min, pool_max, 0);
	const float max_rate = 2e-5f; // m^3/s: about 380 particles per second at V0 = 5.2e-8 m^3
	hsph_suction_id id = add_tool(w, 0.03f, 0.022f, 0.03f, 0.006f, max_rate);
	const double v0 = lattice_volume(w), t_end = test_run_time(1.0, 0.3);
	double worst_step = 0.0, force_y = 0.0;
	uint64_t total = 0;
	int steps = 0;
	while (hsph_world_time(w) < t_end) {
		double t = hsph_world_time(w);
		float pos[3] = { 0.03f + 0.01f * (float)sin(2.0 * PI * t), 0.022f, 0.03f };
		float vel[3] = { 0.01f * 2.0f * (float)PI * (float)cos(2.0 * PI * t), 0.0f, 0.0f };
		ck_assert_int_eq(hsph_suction_set_pose(w, id, pos, vel), HSPH_OK);
		ck_assert_msg(hsph_world_step_toward(w, t_end) == HSPH_OK, "%s", hsph_world_last_error(w));
		hsph_step_stats ss;
		hsph_world_get_step_stats(w, &ss, sizeof ss);
		hsph_sink_stats st;
		ck_assert_int_eq(hsph_suction_get_stats(w, id, HSPH_ALL_PHASES, &st, sizeof st), HSPH_OK);
		double allowed = max_rate * ss.dt + v0;
		double ratio = st.last_step_volume / allowed;
		worst_step = ratio > worst_step ? ratio : worst_step;
		total += st.last_step_particles;
		ck_assert_uint_eq(total, st.removed_particles);
		ck_assert_msg(st.removed_volume <= max_rate * hsph_world_time(w) * (1.0 + 1e-9),
		              "removed %g m^3 by t = %g s, max %g m^3", st.removed_volume, hsph_world_time(w),
		              max_rate * hsph_world_time(w));
		force_y += st.force[1];
		++steps;
	}
	double share = (double)total * v0 / (max_rate * t_end);
	printf("suction: %llu particles (%.1f %% of max_rate x t), worst step %.3f of max_rate dt + V0, "
	       "mean force %.3g N downwards\n",
	       (unsigned long long)total, 100.0 * share, worst_step, -force_y / steps);
	ck_assert_msg(worst_step <= 1.0, "a step removed %g of what it may", worst_step);
	ck_assert_msg(share > 0.8, "the tool took only %.1f %% of its allowance", 100.0 * share);
	ck_assert_msg(force_y < 0.0, "mean force on the tip %g N is not into the pool", force_y / steps);
	hsph_world_destroy(w);
}
END_TEST

// The built-in motion follows position + A sin(2 pi f t) at the end of each step until the host sets
// a pose; an inactive tool neither removes nor draws, and earns no budget.
START_TEST(test_suction_pose_and_switch)
{
	const float box[3] = { 0.06f, 0.06f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 1);
	const float pool_min[3] = { 0.0f, 0.0f, 0.0f }, pool_max[3] = { 0.06f, 0.024f, 0.06f };
	add_block(w, pool_min, pool_max, 0);
	hsph_suction_def s;
	hsph_suction_def_init(&s, sizeof s);
	s.position[0] = 0.03f, s.position[1] = 0.02f, s.position[2] = 0.03f;
	s.radius = 0.006f;
	s.max_rate = 2e-5f;
	s.motion_amplitude[0] = 0.01f;
	s.motion_frequency = 2.0f;
	hsph_suction_id id = { 0, 0 };
	ck_assert_int_eq(hsph_world_add_suction(w, &s, &id), HSPH_OK);
	hsph_sink_stats st;
	for (int k = 0; k < 20; ++k)
		test_step_ok(w, 1e-4);
	hsph_suction_get_stats(w, id, HSPH_ALL_PHASES, &st, sizeof st);
	double t = hsph_world_time(w), omega = 2.0 * PI * 2.0;
	ck_assert_double_eq_tol(st.position[0], 0.03 + 0.01 * sin(omega * t), 1e-7);   // m
	ck_assert_double_eq_tol(st.velocity[0], 0.01 * omega * cos(omega * t), 1e-6);  // m/s
	ck_assert(st.drawn_particles > 0);
	const float p[3] = { 0.02f, 0.021f, 0.025f };
	ck_assert_int_eq(hsph_suction_set_pose(w, id, p, NULL), HSPH_OK);
	test_step_ok(w, 1e-4);
	hsph_suction_get_stats(w, id, HSPH_ALL_PHASES, &st, sizeof st);
	ck_assert(st.position[0] == p[0] && st.position[1] == p[1] && st.velocity[0] == 0.0f);
	ck_assert_int_eq(hsph_suction_set_active(w, id, 0), HSPH_OK);
	uint64_t before = st.removed_particles;
	double carry = st.carry_volume;
	for (int k = 0; k < 50; ++k) {
		test_step_ok(w, 1e-4);
		hsph_suction_get_stats(w, id, HSPH_ALL_PHASES, &st, sizeof st);
		ck_assert_uint_eq(st.last_step_particles, 0);
		ck_assert(st.force[0] == 0.0 && st.force[1] == 0.0 && st.force[2] == 0.0 && st.drawn_particles == 0);
	}
	ck_assert_uint_eq(st.removed_particles, before);
	ck_assert(st.carry_volume == carry);
	ck_assert_int_eq(hsph_suction_set_active(w, id, 1), HSPH_OK);
	for (int k = 0; k < 200; ++k)
		test_step_ok(w, 1e-4);
	hsph_suction_get_stats(w, id, HSPH_ALL_PHASES, &st, sizeof st);
	ck_assert(st.removed_particles > before);
	hsph_world_destroy(w);
}
END_TEST

// What the bookkeeping test knows from its own setup, per phase (blood 0, saline 1): the block it
// added, the particles it removed by id, and its one emitter, outlet and suction tool.
typedef struct known_counts {
	uint64_t initial[2];
	uint64_t host_removed[2];
	hsph_emitter_id emitter;
	uint32_t emitter_phase;
	hsph_outlet_id outlet;
	hsph_suction_id tool;
} known_counts;

// Per phase, the particles counted in the view equal what the test put in (its block, the emitter's
// own count) less what the sinks report they took and what the test removed; and the ledger's entries
// are those numbers. Every term comes from somewhere other than the ledger: a particle lost or
// duplicated anywhere, a sink miscounting or charging the wrong phase, fails it.
static void check_ledger(const hsph_world *w, const known_counts *known)
{
	hsph_particle_view view;
	hsph_world_get_particles(w, &view, sizeof view);
	uint64_t counted[2] = { 0, 0 };
	for (size_t i = 0; i < view.count; ++i) {
		ck_assert_uint_lt(view.phase[i], 2);
		++counted[view.phase[i]];
	}
	hsph_emitter_stats es;
	ck_assert_int_eq(hsph_emitter_get_stats(w, known->emitter, &es, sizeof es), HSPH_OK);
	hsph_volume_stats all;
	ck_assert_int_eq(hsph_world_get_volume_stats(w, HSPH_ALL_PHASES, &all, sizeof all), HSPH_OK);
	ck_assert_uint_eq(all.present_particles, view.count);
	for (uint32_t k = 0; k < 2; ++k) {
		hsph_sink_stats os, ts;
		ck_assert_int_eq(hsph_outlet_get_stats(w, known->outlet, k, &os, sizeof os), HSPH_OK);
		ck_assert_int_eq(hsph_suction_get_stats(w, known->tool, k, &ts, sizeof ts), HSPH_OK);
		uint64_t emitted = k == known->emitter_phase ? es.emitted_particles : 0;
		ck_assert_msg(counted[k] + os.removed_particles + ts.removed_particles + known->host_removed[k] ==
		                  known->initial[k] + emitted,
		              "phase %u: %llu counted + %llu outlet + %llu suction + %llu host != %llu initial + %llu emitted",
		              k, (unsigned long long)counted[k], (unsigned long long)os.removed_particles,
		              (unsigned long long)ts.removed_particles, (unsigned long long)known->host_removed[k],
		              (unsigned long long)known->initial[k], (unsigned long long)emitted);
		hsph_volume_stats v;
		ck_assert_int_eq(hsph_world_get_volume_stats(w, k, &v, sizeof v), HSPH_OK);
		ck_assert_uint_eq(v.present_particles, counted[k]);
		ck_assert_uint_eq(v.initial_particles, known->initial[k]);
		ck_assert_uint_eq(v.emitted_particles, emitted);
		ck_assert_uint_eq(v.outlet_particles, os.removed_particles);
		ck_assert_uint_eq(v.suction_particles, ts.removed_particles);
		ck_assert_uint_eq(v.host_removed_particles, known->host_removed[k]);
		ck_assert_uint_eq(v.unstable_particles, 0);
	}
}

// Blood pool, saline irrigation, an outlet in one corner, a suction tip, and the host taking a few
// particles out by id every 50 steps: after every step the particles of every phase are accounted for.
START_TEST(test_bookkeeping_adds_up)
{
	const float box[3] = { 0.06f, 0.06f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 2);
	known_counts known;
	memset(&known, 0, sizeof known);
	uint32_t saline = add_saline(w);
	ck_assert_uint_eq(saline, 1);
	const float pool_min[3] = { 0.0f, 0.0f, 0.0f }, pool_max[3] = { 0.06f, 0.02f, 0.06f };
	known.initial[0] = add_block(w, pool_min, pool_max, 0);
	// 0.06 x 0.02 x 0.06 m at dx = 4 mm: 15 x 5 x 15 sites.
	ck_assert_uint_eq(known.initial[0], 15 * 5 * 15);
	hsph_emitter_def e = emitter_def(0.015f, 0.045f, 0.03f, 5e-5f);
	e.phase = saline;
	known.emitter = add_emitter(w, &e);
	known.emitter_phase = saline;
	hsph_outlet_def o;
	hsph_outlet_def_init(&o, sizeof o);
	o.shape = HSPH_OUTLET_SPHERE;
	o.center[0] = 0.06f, o.center[1] = 0.0f, o.center[2] = 0.06f;
	o.radius = 0.012f;
	ck_assert_int_eq(hsph_world_add_outlet(w, &o, &known.outlet), HSPH_OK);
	known.tool = add_tool(w, 0.04f, 0.02f, 0.03f, 0.005f, 1e-5f);
	check_ledger(w, &known);
	const double t_end = test_run_time(0.6, 0.2);
	int step = 0;
	while (hsph_world_time(w) < t_end) {
		ck_assert_msg(hsph_world_step_toward(w, t_end) == HSPH_OK, "%s", hsph_world_last_error(w));
		check_ledger(w, &known);
		if (++step % 50 == 0) {
			hsph_particle_view v;
			hsph_world_get_particles(w, &v, sizeof v);
			size_t at[3] = { 0, v.count / 2, v.count - 1 };
			uint32_t ids[3];
			for (int q = 0; q < 3; ++q) {
				ids[q] = v.id[at[q]];
				++known.host_removed[v.phase[at[q]]];
			}
			ck_assert_int_eq(hsph_world_remove_particles(w, 3, ids), HSPH_OK);
			check_ledger(w, &known);
		}
	}
	hsph_volume_stats all;
	hsph_world_get_volume_stats(w, HSPH_ALL_PHASES, &all, sizeof all);
	printf("bookkeeping: %llu initial + %llu emitted = %llu present + %llu outlet + %llu suction + %llu host, "
	       "after %d steps\n",
	       (unsigned long long)all.initial_particles, (unsigned long long)all.emitted_particles,
	       (unsigned long long)all.present_particles, (unsigned long long)all.outlet_particles,
	       (unsigned long long)all.suction_particles, (unsigned long long)all.host_removed_particles, step);
	ck_assert_uint_eq(all.host_removed_particles, known.host_removed[0] + known.host_removed[1]);
	ck_assert(all.emitted_particles > 0 && all.outlet_particles > 0 && all.suction_particles > 0);
	hsph_world_destroy(w);
}
END_TEST

// A block of saline moving at 0.5 m/s into a box outlet: once it must all have entered, all of it is
// gone, counted as saline; and a sphere outlet around part of a resting block takes exactly the
// lattice sites inside it after one step.
START_TEST(test_outlet_removes_what_enters)
{
	const float box[3] = { 0.1f, 0.04f, 0.04f };
	hsph_world *w = make_world(0.0f, box, 1);
	uint32_t saline = add_saline(w);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[0] = 0.0f, b.max[0] = 0.02f;
	b.max[1] = b.max[2] = 0.02f;
	b.velocity[0] = 0.5f;
	b.phase = saline;
	size_t added = 0;
	ck_assert_int_eq(hsph_world_add_block(w, &b, &added), HSPH_OK);
	hsph_outlet_def o;
	hsph_outlet_def_init(&o, sizeof o);
	o.min[0] = 0.07f, o.max[0] = 0.1f;
	o.max[1] = o.max[2] = 0.04f;
	hsph_outlet_id id = { 0, 0 };
	ck_assert_int_eq(hsph_world_add_outlet(w, &o, &id), HSPH_OK);
	// The back of the block reaches x = 0.07 m after 0.14 s at 0.5 m/s; the pressure of its free
	// faces spreads it a little, so allow it twice that.
	advance_to(w, 0.3);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	hsph_sink_stats saline_out, blood_out;
	hsph_outlet_get_stats(w, id, saline, &saline_out, sizeof saline_out);
	hsph_outlet_get_stats(w, id, 0, &blood_out, sizeof blood_out);
	printf("outlet: %zu particles sent, %llu removed, %zu left\n", added, (unsigned long long)saline_out.removed_particles,
	       v.count);
	ck_assert_uint_eq(v.count, 0);
	ck_assert_uint_eq(saline_out.removed_particles, added);
	ck_assert_uint_eq(blood_out.removed_particles, 0);
	hsph_world_destroy(w);

	// Sphere: no gravity, a block at rest, one step of 1e-5 s (nothing moves by more than round-off).
	w = make_world(0.0f, box, 1);
	const float rest_min[3] = { 0.0f, 0.0f, 0.0f }, rest_max[3] = { 0.04f, 0.04f, 0.04f };
	add_block(w, rest_min, rest_max, 0);
	const float c[3] = { 0.02f, 0.02f, 0.02f }, r = 2.3f * DX; // no site within 0.1 dx of the surface
	size_t inside = 0;
	hsph_world_get_particles(w, &v, sizeof v);
	for (size_t i = 0; i < v.count; ++i) {
		float ex = v.x[i] - c[0], ey = v.y[i] - c[1], ez = v.z[i] - c[2];
		inside += ex * ex + ey * ey + ez * ez <= r * r;
	}
	hsph_outlet_def_init(&o, sizeof o);
	o.shape = HSPH_OUTLET_SPHERE;
	memcpy(o.center, c, sizeof o.center);
	o.radius = r;
	ck_assert_int_eq(hsph_world_add_outlet(w, &o, &id), HSPH_OK);
	test_step_ok(w, 1e-5);
	hsph_sink_stats st;
	hsph_outlet_get_stats(w, id, HSPH_ALL_PHASES, &st, sizeof st);
	ck_assert_uint_eq(st.removed_particles, inside);
	ck_assert_uint_eq(st.last_step_particles, inside);
	ck_assert(inside > 30);
	hsph_world_destroy(w);
}
END_TEST

// Saline jetting down into a blood pool for 0.6 s: no blow-up, speeds stay below twice what the jet
// and the fall can give (sqrt(v_jet^2 + 2 g H) = 1.0 m/s; splashes concentrate some of it), densities
// below 1.2 rho0, every emitted particle still there.
START_TEST(test_second_phase_stays_stable)
{
	const float box[3] = { 0.06f, 0.06f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 2);
	uint32_t saline = add_saline(w);
	const float pool_min[3] = { 0.0f, 0.0f, 0.0f }, pool_max[3] = { 0.06f, 0.02f, 0.06f };
	add_block(w, pool_min, pool_max, 0);
	// 50 ml/s: the pool rises by 4 mm in 0.6 s and stays clear of the disc 3 cm above it.
	const float rate = 5e-5f;
	hsph_emitter_def e = emitter_def(0.03f, 0.05f, 0.03f, rate);
	e.phase = saline;
	hsph_emitter_id id = add_emitter(w, &e);
	const double t_end = test_run_time(0.6, 0.2);
	float v_max = 0.0f, rho_max = 0.0f;
	while (hsph_world_time(w) < t_end) {
		ck_assert_msg(hsph_world_step_toward(w, t_end) == HSPH_OK, "%s", hsph_world_last_error(w));
		hsph_step_stats ss;
		hsph_world_get_step_stats(w, &ss, sizeof ss);
		v_max = ss.v_max > v_max ? ss.v_max : v_max;
		rho_max = ss.rho_max > rho_max ? ss.rho_max : rho_max;
	}
	hsph_emitter_stats es;
	hsph_emitter_get_stats(w, id, &es, sizeof es);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	size_t saline_count = 0;
	for (size_t i = 0; i < v.count; ++i)
		saline_count += v.phase[i] == saline;
	double jet = sqrt(es.speed * es.speed + 2.0 * 9.81 * 0.05);
	printf("saline into blood: %zu saline particles, v_max %.3f m/s (free fall %.3f m/s), rho_max %.1f kg/m^3\n",
	       saline_count, v_max, jet, rho_max);
	ck_assert_uint_eq(saline_count, es.emitted_particles);
	ck_assert(saline_count > 0.9 * rate * t_end / lattice_volume(w) - 21);
	ck_assert_msg(v_max < 2.0 * jet, "v_max %g m/s", v_max);
	ck_assert_msg(rho_max < 1.2f * 1060.0f, "rho_max %g kg/m^3", rho_max);
	hsph_world_destroy(w);
}
END_TEST

static void expect_error(hsph_world *w, hsph_result got, hsph_result want, const char *text)
{
	ck_assert_msg(got == want, "got %s, want %s (%s)", hsph_result_string(got), hsph_result_string(want),
	              hsph_world_last_error(w));
	if (text)
		ck_assert_msg(strstr(hsph_world_last_error(w), text) != NULL, "\"%s\" does not say \"%s\"",
		              hsph_world_last_error(w), text);
}

START_TEST(test_error_paths)
{
	const float box[3] = { 0.06f, 0.06f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, 1);
	hsph_emitter_id eid = { 7, 7 };
	hsph_outlet_id oid = { 7, 7 };
	hsph_suction_id sid = { 7, 7 };

	// Emitters.
	expect_error(w, hsph_world_add_emitter(w, NULL, &eid), HSPH_ERROR_INVALID_ARGUMENT, "hsph_emitter_def_init");
	hsph_emitter_def e;
	memset(&e, 0, sizeof e);
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "not initialised");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.name = "bleed";
	e.radius = 0.0f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "emitter bleed: radius = 0");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.center[1] = NAN;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "center");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.center[0] = 0.5f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "outside the domain");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.direction[1] = 0.0f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "direction");
	e = emitter_def(0.03f, 0.03f, 0.03f, -1e-5f);
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "rate = -1e-05");
	e = emitter_def(0.03f, 0.03f, 0.03f, INFINITY);
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "rate = inf");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.phase = 1;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "phase 1 does not exist");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.stop_time = -1.0;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "stop_time = -1");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.start_time = NAN;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "start_time");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.waveform = 5;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "waveform = 5");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.heart_rate = 0.0f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "heart_rate = 0");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.systolic_ratio = 0.5f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "systolic_ratio = 0.5");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.systolic_fraction = 1.5f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "systolic_fraction = 1.5");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.speed = -1.0f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "speed = -1");
	e = emitter_def(0.03f, 0.03f, 0.03f, 1e-5f);
	e.radius = 100.0f;
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_LIMIT, "lattice sites");
	ck_assert_uint_eq(eid.index, 7); // untouched by every failure
	ck_assert_uint_eq(eid.generation, 7);

	// Outlets.
	hsph_outlet_def o;
	memset(&o, 0, sizeof o);
	expect_error(w, hsph_world_add_outlet(w, &o, &oid), HSPH_ERROR_INVALID_ARGUMENT, "hsph_outlet_def_init");
	hsph_outlet_def_init(&o, sizeof o);
	o.name = "drain";
	o.max[0] = -1.0f;
	expect_error(w, hsph_world_add_outlet(w, &o, &oid), HSPH_ERROR_INVALID_ARGUMENT, "outlet drain: max[0] = -1");
	hsph_outlet_def_init(&o, sizeof o);
	o.shape = HSPH_OUTLET_SPHERE;
	expect_error(w, hsph_world_add_outlet(w, &o, &oid), HSPH_ERROR_INVALID_ARGUMENT, "radius = 0");
	o.shape = 9;
	expect_error(w, hsph_world_add_outlet(w, &o, &oid), HSPH_ERROR_INVALID_ARGUMENT, "shape = 9");

	// Suction tools.
	hsph_suction_def s;
	memset(&s, 0, sizeof s);
	expect_error(w, hsph_world_add_suction(w, &s, &sid), HSPH_ERROR_INVALID_ARGUMENT, "hsph_suction_def_init");
	hsph_suction_def_init(&s, sizeof s);
	s.name = "tip";
	expect_error(w, hsph_world_add_suction(w, &s, &sid), HSPH_ERROR_INVALID_ARGUMENT, "suction tip: radius = 0");
	s.radius = 0.005f;
	s.influence_radius = 0.004f;
	expect_error(w, hsph_world_add_suction(w, &s, &sid), HSPH_ERROR_INVALID_ARGUMENT, "influence_radius = 0.004");
	s.influence_radius = 0.0f;
	s.max_rate = NAN;
	expect_error(w, hsph_world_add_suction(w, &s, &sid), HSPH_ERROR_INVALID_ARGUMENT, "max_rate = nan");
	s.max_rate = 1e-6f;
	s.relaxation_time = 0.0f;
	expect_error(w, hsph_world_add_suction(w, &s, &sid), HSPH_ERROR_INVALID_ARGUMENT, "relaxation_time = 0");
	s.relaxation_time = 0.01f;
	s.position[2] = INFINITY;
	expect_error(w, hsph_world_add_suction(w, &s, &sid), HSPH_ERROR_INVALID_ARGUMENT, "position");
	s.position[2] = 0.0f;
	ck_assert_int_eq(hsph_world_add_suction(w, &s, &sid), HSPH_OK);
	ck_assert_uint_eq(sid.index, 1);
	ck_assert_uint_eq(hsph_world_suction_at(w, 0).index, 1);
	ck_assert_uint_eq(hsph_world_suction_at(w, 0).generation, sid.generation);
	ck_assert_uint_eq(hsph_world_suction_at(w, 1).index, 0);
	const float p[3] = { 0.01f, 0.01f, 0.01f }, bad[3] = { 0.0f, NAN, 0.0f };
	const hsph_suction_id second = { 2, sid.generation }, third = { 3, sid.generation };
	expect_error(w, hsph_suction_set_pose(w, second, p, NULL), HSPH_ERROR_NOT_FOUND,
	             "hsph_suction_set_pose: suction tool id (2, ");
	expect_error(w, hsph_suction_set_pose(w, sid, NULL, NULL), HSPH_ERROR_INVALID_ARGUMENT, "position is NULL");
	expect_error(w, hsph_suction_set_pose(w, sid, p, bad), HSPH_ERROR_INVALID_ARGUMENT, "velocity is not finite");
	ck_assert_int_eq(hsph_suction_set_pose(w, sid, p, NULL), HSPH_OK);
	expect_error(w, hsph_suction_set_active(w, third, 0), HSPH_ERROR_NOT_FOUND, "is not a suction tool of this world");

	// Getters.
	hsph_sink_stats ss;
	hsph_emitter_stats es;
	hsph_volume_stats vs;
	const hsph_outlet_id no_outlet = { 1, sid.generation }; // the world has no outlet
	const hsph_emitter_id no_emitter = { 1, sid.generation };
	ck_assert_int_eq(hsph_suction_get_stats(w, sid, HSPH_ALL_PHASES, &ss, sizeof ss), HSPH_OK);
	ck_assert_int_eq(hsph_suction_get_stats(w, sid, 1, &ss, sizeof ss), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_suction_get_stats(w, sid, 0, NULL, sizeof ss), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_outlet_get_stats(w, no_outlet, 0, &ss, sizeof ss), HSPH_ERROR_NOT_FOUND);
	ck_assert_int_eq(hsph_emitter_get_stats(w, no_emitter, &es, sizeof es), HSPH_ERROR_NOT_FOUND);
	ck_assert_int_eq(hsph_world_get_volume_stats(w, 2, &vs, sizeof vs), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_get_volume_stats(NULL, 0, &vs, sizeof vs), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_add_emitter(NULL, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_add_outlet(NULL, &o, &oid), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_world_add_suction(NULL, &s, &sid), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(hsph_suction_set_pose(NULL, sid, p, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	// A short, older struct reads only its own bytes (the name pointer) and keeps defaults elsewhere,
	// so the radius is still 0: refused, not read out of bounds.
	hsph_emitter_def_init(&e, offsetof(hsph_emitter_def, center));
	expect_error(w, hsph_world_add_emitter(w, &e, &eid), HSPH_ERROR_INVALID_ARGUMENT, "radius = 0");
	// Defaults of the inits.
	hsph_emitter_def_init(&e, sizeof e);
	ck_assert(e.direction[1] == 1.0f && e.heart_rate == 72.0f && e.systolic_ratio == 3.0f && e.stop_time == HSPH_NEVER);
	hsph_suction_def_init(&s, sizeof s);
	ck_assert(s.active == 1 && s.max_rate > 0.0f && s.relaxation_time > 0.0f);
	// The world still steps.
	test_step_ok(w, 1e-4);
	hsph_world_destroy(w);
}
END_TEST

// A world with every kind of source, stepped on `threads` threads.
static hsph_world *busy_world(int threads)
{
	const float box[3] = { 0.06f, 0.06f, 0.06f };
	hsph_world *w = make_world(-9.81f, box, threads);
	uint32_t saline = add_saline(w);
	const float pool_min[3] = { 0.0f, 0.0f, 0.0f }, pool_max[3] = { 0.06f, 0.02f, 0.06f };
	add_block(w, pool_min, pool_max, 0);
	hsph_emitter_def e = emitter_def(0.02f, 0.045f, 0.03f, 5e-5f);
	e.phase = saline;
	e.waveform = HSPH_WAVEFORM_PULSATILE;
	add_emitter(w, &e);
	hsph_outlet_def o;
	hsph_outlet_def_init(&o, sizeof o);
	o.shape = HSPH_OUTLET_SPHERE;
	o.radius = 0.01f;
	ck_assert_int_eq(hsph_world_add_outlet(w, &o, NULL), HSPH_OK);
	hsph_suction_def s;
	hsph_suction_def_init(&s, sizeof s);
	s.position[0] = 0.035f, s.position[1] = 0.02f, s.position[2] = 0.03f;
	s.radius = 0.005f;
	s.max_rate = 1e-5f;
	s.motion_amplitude[0] = 0.01f;
	s.motion_frequency = 2.0f;
	ck_assert_int_eq(hsph_world_add_suction(w, &s, NULL), HSPH_OK);
	return w;
}

START_TEST(test_deterministic_across_threads)
{
	const double t_end = test_run_time(0.15, 0.05);
	hsph_world *a = busy_world(1), *b = busy_world(2);
	advance_to(a, t_end);
	advance_to(b, t_end);
	hsph_particle_view va, vb;
	hsph_world_get_particles(a, &va, sizeof va);
	hsph_world_get_particles(b, &vb, sizeof vb);
	hsph_sink_stats sa, sb;
	hsph_suction_get_stats(a, hsph_world_suction_at(a, 0), HSPH_ALL_PHASES, &sa, sizeof sa);
	hsph_suction_get_stats(b, hsph_world_suction_at(b, 0), HSPH_ALL_PHASES, &sb, sizeof sb);
	printf("determinism: %zu particles after %.2f s, %llu taken by suction, on 1 and 2 threads\n", va.count, t_end,
	       (unsigned long long)sa.removed_particles);
	ck_assert_uint_eq(va.count, vb.count);
	ck_assert(sa.removed_particles > 0);
	ck_assert_int_eq(memcmp(va.x, vb.x, va.count * sizeof *va.x), 0);
	ck_assert_int_eq(memcmp(va.y, vb.y, va.count * sizeof *va.y), 0);
	ck_assert_int_eq(memcmp(va.z, vb.z, va.count * sizeof *va.z), 0);
	ck_assert_int_eq(memcmp(va.vx, vb.vx, va.count * sizeof *va.vx), 0);
	ck_assert_int_eq(memcmp(va.vy, vb.vy, va.count * sizeof *va.vy), 0);
	ck_assert_int_eq(memcmp(va.id, vb.id, va.count * sizeof *va.id), 0);
	ck_assert_int_eq(memcmp(va.phase, vb.phase, va.count * sizeof *va.phase), 0);
	ck_assert_int_eq(memcmp(sa.force, sb.force, sizeof sa.force), 0);
	hsph_world_destroy(a);
	hsph_world_destroy(b);
}
END_TEST

// The built-in scene runs: blood pool, saline irrigation and a moving suction tool.
START_TEST(test_suction_scene_runs)
{
	hsph_world *w = test_world_from_scene("suction.ini", NULL);
	advance_to(w, test_run_time(0.3, 0.15)); // the irrigation starts at 0.1 s
	hsph_volume_stats v;
	ck_assert_int_eq(hsph_world_get_volume_stats(w, HSPH_ALL_PHASES, &v, sizeof v), HSPH_OK);
	printf("suction.ini: %llu present, %llu emitted, %llu sucked\n", (unsigned long long)v.present_particles,
	       (unsigned long long)v.emitted_particles, (unsigned long long)v.suction_particles);
	ck_assert(v.emitted_particles > 0);
	ck_assert_uint_eq(v.initial_particles + v.emitted_particles,
	                  v.present_particles + v.outlet_particles + v.suction_particles + v.host_removed_particles);
	hsph_world_destroy(w);
}
END_TEST

Suite *sources_suite(void)
{
	Suite *s = suite_create("sources");
	TCase *tc = tcase_create("sources");
	tcase_set_timeout(tc, 300);
	tcase_add_test(tc, test_emitter_fixed_rate);
	tcase_add_test(tc, test_emitter_pulsatile_rate);
	tcase_add_test(tc, test_emitter_start_stop);
	tcase_add_test(tc, test_emitter_at_particle_limit);
	tcase_add_test(tc, test_emitted_spacing);
	tcase_add_test(tc, test_suction_rate_limit);
	tcase_add_test(tc, test_suction_pose_and_switch);
	tcase_add_test(tc, test_bookkeeping_adds_up);
	tcase_add_test(tc, test_outlet_removes_what_enters);
	tcase_add_test(tc, test_second_phase_stays_stable);
	tcase_add_test(tc, test_error_paths);
	tcase_add_test(tc, test_deterministic_across_threads);
	tcase_add_test(tc, test_suction_scene_runs);
	suite_add_tcase(s, tc);
	return s;
}
