// Host hooks (src/world/host.c, src/boundary/tools.c, include/hemosph/host.h): callbacks and their
// rules, the acceleration field, attributes through the sort, viscosities, rigid tools and their
// feedback, queries, the host task system, misuse and log hooks.
#define _POSIX_C_SOURCE 200809L

#include <check.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/host.h"
#include "suites.h"
#include "test_util.h"
#include "world/world.h"

static hsph_world *make_world(float gravity_y, int threads)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.001f;
	def.gravity[1] = gravity_y;
	def.surface_tension = 0.0f;
	def.num_threads = threads;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.04f;
	hsph_world *w = NULL;
	char error[256];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

static void add_cube(hsph_world *w, float lo, float hi, float vx)
{
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	for (int a = 0; a < 3; ++a) {
		b.min[a] = lo;
		b.max[a] = hi;
	}
	b.velocity[0] = vx;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
}

typedef struct callback_log {
	int calls[2];
	double last_time[2], last_dt[2];
	hsph_result nested_step, nested_add;
	int misuse;
} callback_log;

static void on_step(hsph_world *w, hsph_step_phase phase, double time, double dt, void *user)
{
	callback_log *log = user;
	log->calls[phase]++;
	log->last_time[phase] = time;
	log->last_dt[phase] = dt;
	if (phase == HSPH_STEP_POST && log->calls[phase] == 1) {
		log->nested_step = hsph_world_step(w, 1e-4); // not allowed from a callback
		float p[3] = { 0.02f, 0.02f, 0.02f };
		log->nested_add = hsph_world_add_particles(w, 1, p, NULL, NULL);
		hsph_world_destroy(w); // refused: the step is still using the world
	}
}

static void on_misuse(const char *function, const char *message, void *user)
{
	(void)function;
	(void)message;
	++*(int *)user;
}

START_TEST(test_step_callbacks)
{
	hsph_world *w = make_world(-9.81f, 1);
	add_cube(w, 0.01f, 0.02f, 0.0f);
	callback_log log;
	memset(&log, 0, sizeof log);
	int misuse = 0;
	hsph_set_misuse_handler(on_misuse, &misuse);
	uint32_t pre, post;
	ck_assert_int_eq(hsph_world_add_step_callback(w, HSPH_STEP_PRE, on_step, &log, &pre), HSPH_OK);
	ck_assert_int_eq(hsph_world_add_step_callback(w, HSPH_STEP_POST, on_step, &log, &post), HSPH_OK);
	for (int k = 0; k < 5; ++k)
		test_step_ok(w, 1e-4);
	ck_assert_int_eq(log.calls[HSPH_STEP_PRE], 5);
	ck_assert_int_eq(log.calls[HSPH_STEP_POST], 5);
	ck_assert(fabs(log.last_time[HSPH_STEP_PRE] - 4e-4) < 1e-12 && fabs(log.last_dt[HSPH_STEP_POST] - 1e-4) < 1e-12);
	ck_assert_int_eq(log.nested_step, HSPH_ERROR_STATE);
	ck_assert_int_eq(log.nested_add, HSPH_ERROR_STATE);
	ck_assert_int_ge(misuse, 3); // step, add and destroy from inside the callback
	ck_assert_int_eq(hsph_world_remove_step_callback(w, pre), HSPH_OK);
	ck_assert_int_eq(hsph_world_remove_step_callback(w, pre), HSPH_ERROR_NOT_FOUND);
	test_step_ok(w, 1e-4);
	ck_assert_int_eq(log.calls[HSPH_STEP_PRE], 5);
	ck_assert_int_eq(log.calls[HSPH_STEP_POST], 6);
	// Misuse outside a world: the handler hears of it, nothing crashes.
	int before = misuse;
	ck_assert_int_eq(hsph_world_step(NULL, 0.0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_gt(misuse, before);
	// Definitions that never went through their _init function: misuse, and an error that says which.
	hsph_block_def raw_block;
	memset(&raw_block, 0, sizeof raw_block);
	before = misuse;
	ck_assert_int_eq(hsph_world_add_block(w, &raw_block, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(misuse, before + 1);
	ck_assert(strstr(hsph_world_last_error(w), "hsph_block_def_init()") != NULL);
	hsph_tool_def raw_tool;
	memset(&raw_tool, 0xff, sizeof raw_tool);
	ck_assert_int_eq(hsph_world_add_tool(w, &raw_tool, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(misuse, before + 2);
	hsph_world_def raw_world;
	memset(&raw_world, 0, sizeof raw_world);
	hsph_world *none = NULL;
	ck_assert_int_eq(hsph_world_create(&raw_world, &none, NULL, 0), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_int_eq(misuse, before + 3);
	hsph_set_misuse_handler(NULL, NULL);
	hsph_world_destroy(w);
}
END_TEST

// A uniform external acceleration on a free blob without gravity: the centre of mass accelerates at
// exactly that rate (the internal forces cancel), v_cm = a t.
static void push_x(const hsph_field_batch *b, void *user)
{
	float a = *(const float *)user;
	for (size_t i = 0; i < b->count; ++i)
		b->ax[i] += a;
}

START_TEST(test_acceleration_field)
{
	hsph_world *w = make_world(0.0f, 2);
	add_cube(w, 0.015f, 0.025f, 0.0f);
	float a = 2.0f;
	ck_assert_int_eq(hsph_world_set_acceleration_field(w, push_x, &a), HSPH_OK);
	const double t_end = 0.01;
	while (hsph_world_time(w) < t_end)
		test_step_ok(w, 2e-4);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	double vx = 0.0;
	for (size_t i = 0; i < v.count; ++i)
		vx += v.vx[i];
	vx /= (double)v.count;
	printf("host: field of 2 m/s^2 for %.3f s: centre-of-mass velocity %.6f m/s (exact %.6f)\n", hsph_world_time(w), vx,
	       a * hsph_world_time(w));
	ck_assert_msg(fabs(vx - a * hsph_world_time(w)) < 1e-3 * a * hsph_world_time(w), "v_cm %g", vx);
	hsph_world_destroy(w);
}
END_TEST

// An attribute follows its particle through the re-sorting of every list build; viscosities too.
START_TEST(test_attributes_follow_particles)
{
	hsph_world *w = make_world(-9.81f, 2);
	add_cube(w, 0.005f, 0.02f, 0.3f);
	uint32_t tag;
	ck_assert_int_eq(hsph_world_add_attribute(w, "tag", -1.0f, &tag), HSPH_OK);
	ck_assert_int_eq(hsph_world_add_attribute(w, "tag", 0.0f, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	uint32_t found = 99;
	ck_assert_int_eq(hsph_world_find_attribute(w, "tag", &found), HSPH_OK);
	ck_assert_uint_eq(found, tag);
	ck_assert_int_eq(hsph_world_find_attribute(w, "age", NULL), HSPH_ERROR_NOT_FOUND);
	float *values;
	size_t n;
	ck_assert_int_eq(hsph_world_attribute_values(w, tag, &values, &n), HSPH_OK);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	for (size_t i = 0; i < n; ++i)
		values[i] = (float)v.id[i];
	float *mu;
	ck_assert_int_eq(hsph_world_viscosity_values(w, &mu, &n), HSPH_OK);
	for (size_t i = 0; i < n; ++i)
		mu[i] = 1e-3f * (float)(v.id[i] % 7);
	uint64_t builds0 = w->list_builds;
	for (int k = 0; k < 200; ++k)
		test_step_ok(w, HSPH_DT_AUTO);
	ck_assert_msg(w->list_builds > builds0 + 2, "the particles should have been re-sorted");
	// A particle added now gets the initial value.
	float p[3] = { 0.035f, 0.035f, 0.035f };
	ck_assert_int_eq(hsph_world_add_particles(w, 1, p, NULL, NULL), HSPH_OK);
	ck_assert_int_eq(hsph_world_attribute_values(w, tag, &values, &n), HSPH_OK);
	ck_assert_int_eq(hsph_world_viscosity_values(w, &mu, &n), HSPH_OK);
	hsph_world_get_particles(w, &v, sizeof v);
	size_t wrong = 0;
	for (size_t i = 0; i < n; ++i) {
		if (v.id[i] == n - 1) {
			ck_assert(values[i] == -1.0f);
			continue;
		}
		wrong += values[i] != (float)v.id[i] || mu[i] != 1e-3f * (float)(v.id[i] % 7);
	}
	ck_assert_uint_eq(wrong, 0);
	hsph_world_destroy(w);
}
END_TEST

typedef struct feedback_reader {
	const hsph_world *w;
	hsph_tool_id tool;
	volatile int stop;
	uint64_t reads, bad;
} feedback_reader;

static void *read_feedback(void *arg)
{
	feedback_reader *r = arg;
	uint64_t last_step = 0;
	while (!r->stop) {
		hsph_tool_feedback f;
		if (hsph_tool_get_feedback(r->w, r->tool, &f, sizeof f) != HSPH_OK) {
			r->bad++;
			continue;
		}
		// Never a half-written record: steps only grow, the time belongs to the step, values are finite.
		if (f.step < last_step || !isfinite(f.force[0] + f.force[1] + f.force[2] + f.torque[0]) ||
		    (f.step > 0 && !(f.time > 0.0)))
			r->bad++;
		last_step = f.step;
		r->reads++;
	}
	return NULL;
}

// A blob thrown at a fixed box tool, no gravity: the fluid bounces off, and the impulse the tool
// reports is exactly minus the momentum the fluid lost; an off-centre hit gives a torque of the right
// sign. Meanwhile another thread reads the feedback without ever seeing a torn record.
START_TEST(test_tool_feedback)
{
	hsph_world *w = make_world(0.0f, 2);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[0] = 0.006f, b.max[0] = 0.014f; // 8 mm cube centred at y = z = 18 mm, far from every wall
	b.min[1] = b.min[2] = 0.014f;
	b.max[1] = b.max[2] = 0.022f;
	b.velocity[0] = 1.0f;
	ck_assert_int_eq(hsph_world_add_block(w, &b, NULL), HSPH_OK);
	hsph_tool_def t;
	hsph_tool_def_init(&t, sizeof t);
	t.shape = HSPH_TOOL_BOX;
	t.half_extents[0] = 0.002f, t.half_extents[1] = 0.01f, t.half_extents[2] = 0.01f;
	t.position[0] = 0.022f, t.position[1] = 0.021f, t.position[2] = 0.018f; // centre above the blob's: torque about z
	hsph_tool_id tool;
	ck_assert_int_eq(hsph_world_add_tool(w, &t, &tool), HSPH_OK);
	ck_assert_uint_eq(tool.index, 1);
	feedback_reader reader = { w, tool, 0, 0, 0 };
	pthread_t thread;
	ck_assert_int_eq(pthread_create(&thread, NULL, read_feedback, &reader), 0);
	test_step_ok(w, 1e-4);
	double p0 = 0.0, impulse = 0.0, torque_z = 0.0;
	const particle_store *ps = &w->particles;
	for (size_t i = 0; i < ps->count; ++i)
		p0 += w->sph.mass * ps->vhx[i];
	while (hsph_world_time(w) < 0.014) {
		test_step_ok(w, 1e-4);
		hsph_tool_feedback f;
		ck_assert_int_eq(hsph_tool_get_feedback(w, tool, &f, sizeof f), HSPH_OK);
		impulse += f.force[0] * 1e-4;
		torque_z += f.torque[2] * 1e-4;
	}
	reader.stop = 1;
	pthread_join(thread, NULL);
	double p1 = 0.0;
	for (size_t i = 0; i < ps->count; ++i)
		p1 += w->sph.mass * ps->vhx[i];
	printf("host: blob on a box tool: fluid x-momentum %.4e -> %.4e kg m/s, tool impulse %.4e N s, angular impulse "
	       "%.3e N m s; %llu feedback reads from another thread, %llu bad\n",
	       p0, p1, impulse, torque_z, (unsigned long long)reader.reads, (unsigned long long)reader.bad);
	ck_assert_msg(p1 < 0.5 * p0, "the tool should have stopped the blob (%g of %g)", p1, p0);
	ck_assert_msg(fabs(impulse - (p0 - p1)) < 1e-6 * p0 + 1e-3 * fabs(impulse), "impulse %g vs momentum lost %g", impulse,
	              p0 - p1);
	// The blob hits the lower half of the tool's face: a push in +x below the centre turns it about +z.
	ck_assert_msg(torque_z > 0.0, "angular impulse %g", torque_z);
	ck_assert_uint_gt(reader.reads, 0);
	ck_assert_uint_eq(reader.bad, 0);
	hsph_world_destroy(w);
}
END_TEST

// A sphere tool held still in a pool at rest: the force the fluid exerts on it is the buoyancy
// rho0 g V (Archimedes), and steady -- the haptic feedback of a submerged instrument. The tool counts
// in the fluid's density and pushes with the mirrored pressure (boundary/tools.c: tool_tables); with the penalty
// contact alone the mean was 36 % low, because the layer next to the tool missed its neighbours'
// density and sat in a pressure-free gap.
START_TEST(test_tool_buoyancy)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.001f;
	def.surface_tension = 0.0f;
	// The pool's lattice has a staircase hole around the sphere; with a viscous fluid the waves that
	// filling it starts die within ~0.1 s (at 0.05 Pa s they ring for seconds and the force with them).
	def.viscosity = 0.5f;
	def.num_threads = 2;
	def.domain_max[0] = 0.016f;
	def.domain_max[1] = 0.024f;
	def.domain_max[2] = 0.016f;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	const float R = 0.003f, centre[3] = { 0.008f, 0.008f, 0.008f };
	// The pool's lattice without the sites within R + dx/2 of the centre (where the tool is).
	float *pos = malloc(3 * 16 * 16 * 16 * sizeof *pos);
	size_t n = 0;
	for (int i = 0; i < 16; ++i)
		for (int j = 0; j < 16; ++j)
			for (int k = 0; k < 16; ++k) {
				float p[3] = { (i + 0.5f) * 1e-3f, (j + 0.5f) * 1e-3f, (k + 0.5f) * 1e-3f };
				float d2 = 0.0f;
				for (int a = 0; a < 3; ++a)
					d2 += (p[a] - centre[a]) * (p[a] - centre[a]);
				if (d2 < (R + 0.5e-3f) * (R + 0.5e-3f))
					continue;
				memcpy(pos + 3 * n++, p, sizeof p);
			}
	ck_assert_int_eq(hsph_world_add_particles(w, n, pos, NULL, NULL), HSPH_OK);
	free(pos);
	hsph_tool_def t;
	hsph_tool_def_init(&t, sizeof t);
	t.shape = HSPH_TOOL_SPHERE;
	t.radius = R;
	memcpy(t.position, centre, sizeof centre);
	hsph_tool_id tool;
	ck_assert_int_eq(hsph_world_add_tool(w, &t, &tool), HSPH_OK);
	const double rho0 = def.rest_density, volume = 4.0 / 3.0 * M_PI * R * R * R;
	const double buoyancy = rho0 * 9.81 * volume;
	const double settle = test_run_time(0.2, 0.05), average = test_run_time(0.1, 0.03);
	double sum = 0.0, sum2 = 0.0, time = 0.0;
	uint64_t zero_reads = 0, reads = 0;
	while (hsph_world_time(w) < settle + average) {
		test_step_ok(w, HSPH_DT_AUTO);
		if (hsph_world_time(w) <= settle)
			continue;
		hsph_tool_feedback f;
		ck_assert_int_eq(hsph_tool_get_feedback(w, tool, &f, sizeof f), HSPH_OK);
		hsph_step_stats st;
		hsph_world_get_step_stats(w, &st, sizeof st);
		sum += f.force[1] * st.dt;
		sum2 += f.force[1] * f.force[1] * st.dt;
		time += st.dt;
		zero_reads += f.force[1] == 0.0f;
		++reads;
	}
	double mean = sum / time, rms = sqrt(fmax(sum2 / time - mean * mean, 0.0));
	printf("host: sphere tool (R = %.0f mm) still in a pool: mean upward force %.4e N vs buoyancy %.4e N (%+.1f %%), "
	       "fluctuation %.1f %% rms, %llu of %llu reads zero\n",
	       R * 1e3, mean, buoyancy, 100.0 * (mean / buoyancy - 1.0), 100.0 * rms / buoyancy,
	       (unsigned long long)zero_reads, (unsigned long long)reads);
	// Still settling in the short (sanitizer) run: -19 % at 0.05 s, -7 % at 0.2 s, -6 % at 0.5 s.
	const double tolerance = test_run_time(0.12, 0.3);
	ck_assert_msg(fabs(mean / buoyancy - 1.0) < tolerance, "mean force %g N vs buoyancy %g N", mean, buoyancy);
	ck_assert_msg(rms < 0.2 * buoyancy, "force fluctuates by %g N rms around %g N", rms, mean);
	ck_assert_uint_eq(zero_reads, 0);
	hsph_world_destroy(w);
}
END_TEST

// A no-slip tool (friction = 1) moved through a small viscous pool: the fluid's viscosity acts on it,
// so its feedback holds a drag against the motion that the free-slip tool (the default, friction = 0)
// does not feel, and particles beside it are carried along; the force and the fluid are bitwise the
// same on 1, 2 and 3 threads (the contacts are summed in particle order). The drag against Stokes'
// law is the validation case sphere_drag (docs/validation.md, section 7).
typedef struct friction_run {
	double drag, lateral;     // mean -F_x and |F_y| + |F_z| over the last half of the steps, N
	double carried;           // mean vx of the particles within dx of the tool's surface, m/s
	hsph_tool_feedback last;
	float *vx;                // every particle's vx after the run, by id
	size_t count;
} friction_run;

static void run_friction_tool(float friction, int threads, friction_run *out)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.001f;
	def.gravity[1] = 0.0f;
	def.surface_tension = 0.0f;
	def.viscosity = 1.0f;
	def.stiffness = 1.0f;
	def.num_threads = threads;
	def.domain_max[0] = def.domain_max[1] = def.domain_max[2] = 0.012f;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	hsph_tool_def t;
	hsph_tool_def_init(&t, sizeof t);
	ck_assert_float_eq(t.friction, 0.0f); // free slip unless asked for
	t.friction = -1.0f;
	ck_assert_int_eq(hsph_world_add_tool(w, &t, NULL), HSPH_ERROR_INVALID_ARGUMENT);
	const float R = 0.002f, centre[3] = { 0.005f, 0.006f, 0.006f }, U = 0.01f;
	t.friction = friction;
	t.radius = R;
	memcpy(t.position, centre, sizeof centre);
	hsph_tool_id tool;
	ck_assert_int_eq(hsph_world_add_tool(w, &t, &tool), HSPH_OK);
	float pos[3 * 12 * 12 * 12];
	size_t n = 0;
	for (int i = 0; i < 12; ++i)
		for (int j = 0; j < 12; ++j)
			for (int k = 0; k < 12; ++k) {
				float p[3] = { (i + 0.5f) * 1e-3f, (j + 0.5f) * 1e-3f, (k + 0.5f) * 1e-3f }, d2 = 0.0f;
				for (int a = 0; a < 3; ++a)
					d2 += (p[a] - centre[a]) * (p[a] - centre[a]);
				if (d2 >= (R + 0.5e-3f) * (R + 0.5e-3f))
					memcpy(pos + 3 * n++, p, sizeof p);
			}
	ck_assert_int_eq(hsph_world_add_particles(w, n, pos, NULL, NULL), HSPH_OK);
	const int steps = 120;
	const float velocity[3] = { U, 0.0f, 0.0f };
	memset(out, 0, sizeof *out);
	for (int s = 0; s < steps; ++s) {
		float at[3] = { centre[0] + U * (float)hsph_world_time(w), centre[1], centre[2] };
		ck_assert_int_eq(hsph_tool_set_pose(w, tool, at, NULL, velocity, NULL), HSPH_OK);
		test_step_ok(w, 2e-4);
		ck_assert_int_eq(hsph_tool_get_feedback(w, tool, &out->last, sizeof out->last), HSPH_OK);
		if (s >= steps / 2) {
			out->drag += -out->last.force[0] / (steps / 2);
			out->lateral += (fabs(out->last.force[1]) + fabs(out->last.force[2])) / (steps / 2);
		}
	}
	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(w, &v, sizeof v), HSPH_OK);
	out->count = v.count;
	out->vx = calloc(v.count, sizeof *out->vx);
	ck_assert_ptr_nonnull(out->vx);
	float now[3] = { centre[0] + U * (float)hsph_world_time(w), centre[1], centre[2] };
	size_t near = 0;
	for (size_t i = 0; i < v.count; ++i) {
		ck_assert_uint_lt(v.id[i], v.count);
		out->vx[v.id[i]] = v.vx[i];
		float d[3] = { v.x[i] - now[0], v.y[i] - now[1], v.z[i] - now[2] };
		if (sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) < R + 1e-3f) {
			out->carried += v.vx[i];
			++near;
		}
	}
	ck_assert_uint_gt(near, 0);
	out->carried /= (double)near;
	hsph_world_destroy(w);
}

START_TEST(test_tool_friction)
{
	friction_run slip, stick[3];
	run_friction_tool(0.0f, 1, &slip);
	for (int k = 0; k < 3; ++k)
		run_friction_tool(1.0f, k + 1, &stick[k]);
	const double stokes = 6.0 * M_PI * 1.0 * 0.002 * 0.01;
	printf("host: sphere tool (R = 2 mm) dragged at 1 cm/s through 1 Pa s: mean drag %.3e N no-slip, %.3e N free-slip "
	       "(6 pi mu R U = %.3e N); fluid within dx of the surface moves at %.2f U (free-slip %.2f U)\n",
	       stick[0].drag, slip.drag, stokes, stick[0].carried / 0.01, slip.carried / 0.01);
	// The viscous drag is there and opposes the motion; the free-slip tool feels much less of it and
	// carries the fluid beside it less.
	ck_assert_msg(stick[0].drag > 0.3 * stokes, "no-slip drag %g N", stick[0].drag);
	ck_assert_msg(stick[0].drag > 1.5 * slip.drag, "no-slip %g N vs free-slip %g N", stick[0].drag, slip.drag);
	ck_assert_msg(stick[0].carried > slip.carried + 0.1 * 0.01, "carried %g vs %g m/s", stick[0].carried, slip.carried);
	ck_assert_msg(stick[0].lateral < 0.05 * stick[0].drag, "lateral %g N", stick[0].lateral);
	for (int k = 1; k < 3; ++k) {
		ck_assert_uint_eq(stick[k].count, stick[0].count);
		ck_assert_int_eq(memcmp(stick[k].last.force, stick[0].last.force, sizeof stick[0].last.force), 0);
		ck_assert_int_eq(memcmp(stick[k].last.torque, stick[0].last.torque, sizeof stick[0].last.torque), 0);
		ck_assert_int_eq(memcmp(stick[k].vx, stick[0].vx, stick[0].count * sizeof *stick[0].vx), 0);
	}
	free(slip.vx);
	for (int k = 0; k < 3; ++k)
		free(stick[k].vx);
}
END_TEST

// The host's own task system (here: a serial one that hands out ranges in reverse order, to show the
// order does not matter) gives bitwise the same particles as OpenMP threads.
static void *reverse_enqueue(hsph_task_fn *task, size_t count, size_t min_range, void *task_context, void *user)
{
	(void)min_range;
	++*(int *)user;
	for (size_t k = count; k-- > 0;)
		task(k, k + 1, (int)k, task_context);
	return NULL;
}

static void no_finish(void *handle, void *user)
{
	(void)handle;
	(void)user;
}

START_TEST(test_task_system)
{
	hsph_world *a = make_world(-9.81f, 3), *b = make_world(-9.81f, 1);
	add_cube(a, 0.002f, 0.03f, 0.0f);
	add_cube(b, 0.002f, 0.03f, 0.0f);
	int tasks = 0;
	ck_assert_int_eq(hsph_world_set_task_system(b, reverse_enqueue, no_finish, 3, &tasks), HSPH_OK);
	ck_assert_int_eq(hsph_world_set_task_system(b, reverse_enqueue, NULL, 3, &tasks), HSPH_ERROR_INVALID_ARGUMENT);
	for (int k = 0; k < 30; ++k) {
		test_step_ok(a, HSPH_DT_AUTO);
		test_step_ok(b, HSPH_DT_AUTO);
	}
	ck_assert_int_gt(tasks, 30);
	hsph_particle_view va, vb;
	hsph_world_get_particles(a, &va, sizeof va);
	hsph_world_get_particles(b, &vb, sizeof vb);
	ck_assert_uint_eq(va.count, vb.count);
	ck_assert(memcmp(va.x, vb.x, va.count * sizeof *va.x) == 0);
	ck_assert(memcmp(va.vy, vb.vy, va.count * sizeof *va.vy) == 0);
	ck_assert(memcmp(va.id, vb.id, va.count * sizeof *va.id) == 0);
	hsph_world_destroy(a);
	hsph_world_destroy(b);
}
END_TEST

typedef struct log_record {
	int errors;
	char last[256];
} log_record;

static void on_log(hsph_log_level level, const char *message, void *user)
{
	log_record *r = user;
	if (level == HSPH_LOG_ERROR) {
		r->errors++;
		snprintf(r->last, sizeof r->last, "%s", message);
	}
}

START_TEST(test_queries_and_log)
{
	hsph_world *w = make_world(0.0f, 1);
	add_cube(w, 0.01f, 0.02f, 0.0f); // 10 x 10 x 10 particles at 10.5 ... 19.5 mm
	uint32_t ids[200];
	size_t n = 0;
	const float lo[3] = { 0.0f, 0.0f, 0.0f }, hi[3] = { 0.012f, 0.04f, 0.04f };
	ck_assert_int_eq(hsph_world_query_box(w, lo, hi, ids, 200, &n), HSPH_OK);
	ck_assert_uint_eq(n, 200); // the two layers at x = 10.5 and 11.5 mm
	ck_assert_int_eq(hsph_world_query_box(w, lo, hi, NULL, 0, &n), HSPH_OK);
	ck_assert_uint_eq(n, 200);
	hsph_phase_summary s;
	ck_assert_int_eq(hsph_world_phase_summary(w, 0, &s, sizeof s), HSPH_OK);
	ck_assert_uint_eq(s.particles, 1000);
	ck_assert_msg(fabs(s.mean_position[0] - 0.015) < 1e-6, "mean x %.9g m", s.mean_position[0]);
	ck_assert_msg(fabs(s.volume - 1000.0 * w->sph.volume) < 1e-15, "volume %g m^3", s.volume);
	ck_assert_int_eq(hsph_world_phase_summary(w, 3, &s, sizeof s), HSPH_ERROR_NOT_FOUND);
	log_record r;
	memset(&r, 0, sizeof r);
	hsph_set_log(on_log, HSPH_LOG_WARNING, &r);
	ck_assert_int_eq(hsph_world_step(w, 5.0), HSPH_ERROR_INVALID_ARGUMENT);
	hsph_set_log(NULL, HSPH_LOG_WARNING, NULL);
	ck_assert_int_eq(r.errors, 1);
	ck_assert_msg(strstr(r.last, "dt = 5") != NULL, "%s", r.last);
	hsph_world_destroy(w);
}
END_TEST

// A pool of fluid resting on a floor that the host owns (two triangles, 4 mm above the domain's floor,
// wider than the pool): the time-averaged sum of the forces the library returns on the floor's
// vertices is the weight of the fluid, and no particle falls through. Then the host lifts the floor
// at 5 cm/s through hsph_host_surface_update: the pool rides up with it.
static void floor_at(float y, float pos[12])
{
	const float corners[4][2] = { { -0.004f, -0.004f }, { 0.016f, -0.004f }, { 0.016f, 0.016f }, { -0.004f, 0.016f } };
	for (int k = 0; k < 4; ++k) {
		pos[3 * k + 0] = corners[k][0];
		pos[3 * k + 1] = y;
		pos[3 * k + 2] = corners[k][1];
	}
}

static double mean_y(const hsph_world *w, float *lowest)
{
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	double sum = 0.0;
	float low = INFINITY;
	for (size_t i = 0; i < v.count; ++i) {
		sum += v.y[i];
		low = v.y[i] < low ? v.y[i] : low;
	}
	*lowest = low;
	return sum / (double)v.count;
}

START_TEST(test_host_surface_carries_weight)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.001f;
	def.surface_tension = 0.0f;
	def.viscosity = 0.05f; // a viscous pool settles within the run
	def.num_threads = 2;
	def.domain_max[0] = 0.012f;
	def.domain_max[1] = 0.03f;
	def.domain_max[2] = 0.012f;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, NULL, 0), HSPH_OK);
	const float floor_y = 0.004f;
	float pos[12];
	floor_at(floor_y, pos);
	// Counter-clockwise seen from above: the normal points up, into the fluid.
	const uint32_t tris[6] = { 0, 2, 1, 0, 3, 2 };
	hsph_host_surface_id surface = { 0, 0 };
	ck_assert_int_eq(hsph_world_add_host_surface(w, 4, pos, 2, tris, &surface), HSPH_OK);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	b.min[1] = floor_y; // the first layer sits dx/2 above the floor
	b.max[0] = 0.012f;
	b.max[1] = b.min[1] + 0.008f;
	b.max[2] = 0.012f;
	size_t n = 0;
	ck_assert_int_eq(hsph_world_add_block(w, &b, &n), HSPH_OK);
	ck_assert_uint_eq(n, 12 * 8 * 12);
	hsph_world_info info;
	hsph_world_get_info(w, &info, sizeof info);
	const double weight = (double)n * info.particle_mass * 9.81;

	const double settle = test_run_time(0.08, 0.02), average = test_run_time(0.06, 0.02);
	double force_dt = 0.0, time = 0.0;
	float lowest = 1.0f;
	while (hsph_world_time(w) < settle + average) {
		test_step_ok(w, HSPH_DT_AUTO);
		const float *f = NULL;
		size_t count = 0;
		ck_assert_int_eq(hsph_host_surface_forces(w, surface, &f, &count), HSPH_OK);
		ck_assert_uint_eq(count, 4);
		hsph_step_stats st;
		hsph_world_get_step_stats(w, &st, sizeof st);
		if (hsph_world_time(w) > settle) {
			double fy = 0.0;
			for (size_t k = 0; k < count; ++k)
				fy += f[3 * k + 1];
			force_dt += fy * st.dt;
			time += st.dt;
		}
		float low;
		mean_y(w, &low);
		lowest = low < lowest ? low : lowest;
	}
	double mean = -force_dt / time;
	printf("host surface: %zu particles on a host-owned floor: mean downward force %.4e N vs weight %.4e N "
	       "(%+.1f %%), lowest particle %.3f mm above the floor\n",
	       n, mean, weight, 100.0 * (mean / weight - 1.0), 1e3 * (lowest - floor_y));
	ck_assert_msg(fabs(mean / weight - 1.0) < 0.05, "mean force %g N vs weight %g N", mean, weight);
	ck_assert_msg(lowest > floor_y + 0.1e-3f, "a particle got to %g m, the floor is at %g m", lowest, floor_y);

	// Lift the floor by 2 mm at 5 cm/s.
	float start_low;
	double start_mean = mean_y(w, &start_low);
	const float speed = 0.05f;
	const double t0 = hsph_world_time(w), lift_time = 0.04;
	float vel[12] = { 0 };
	for (int k = 0; k < 4; ++k)
		vel[3 * k + 1] = speed;
	while (hsph_world_time(w) < t0 + lift_time) {
		floor_at(floor_y + speed * (float)(hsph_world_time(w) - t0), pos);
		ck_assert_int_eq(hsph_host_surface_update(w, surface, pos, vel), HSPH_OK);
		test_step_ok(w, HSPH_DT_AUTO);
		float low;
		mean_y(w, &low);
		float now_floor = floor_y + speed * (float)(hsph_world_time(w) - t0);
		ck_assert_msg(low > now_floor - 0.1e-3f, "a particle at %g m is below the moving floor at %g m", low, now_floor);
	}
	float end_low;
	double rise = mean_y(w, &end_low) - start_mean;
	printf("host surface: floor lifted %.2f mm, the pool's mean height rose %.2f mm\n", 1e3 * speed * lift_time,
	       1e3 * rise);
	ck_assert_msg(fabs(rise - speed * lift_time) < 0.5e-3, "rise %g m for a lift of %g m", rise, speed * lift_time);
	hsph_world_destroy(w);
}
END_TEST

Suite *host_suite(void)
{
	Suite *s = suite_create("host");
	TCase *tc = tcase_create("host");
	tcase_set_timeout(tc, 300);
	tcase_add_test(tc, test_step_callbacks);
	tcase_add_test(tc, test_acceleration_field);
	tcase_add_test(tc, test_attributes_follow_particles);
	tcase_add_test(tc, test_tool_feedback);
	tcase_add_test(tc, test_tool_buoyancy);
	tcase_add_test(tc, test_tool_friction);
	tcase_add_test(tc, test_task_system);
	tcase_add_test(tc, test_queries_and_log);
	tcase_add_test(tc, test_host_surface_carries_weight);
	suite_add_tcase(s, tc);
	return s;
}
