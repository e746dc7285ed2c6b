// Host hooks (include/hemosph/host.h). See host.h (private) for where a step calls them.
#include "world/host.h"

#include "base/alloc.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tissue/fem.h"
#include "fluid/grid.h"
#include "world/params.h"

// ---------------------------------------------------------------------------------------------------
// Process-wide hooks

static hsph_log_fn *log_sink;
static hsph_log_level log_min_level = HSPH_LOG_WARNING;
static void *log_user;
static hsph_misuse_fn *misuse_handler;
static void *misuse_user;

void hsph_set_log(hsph_log_fn *log, hsph_log_level min_level, void *user)
{
	log_sink = log;
	log_min_level = min_level;
	log_user = user;
}

void hsph_set_misuse_handler(hsph_misuse_fn *handler, void *user)
{
	misuse_handler = handler;
	misuse_user = user;
}

void hsph__host_log(hsph_log_level level, const char *message)
{
	if (log_sink != NULL && level >= log_min_level)
		log_sink(level, message, log_user);
}

void hsph__host_misuse(const char *function, const char *message)
{
	if (misuse_handler != NULL)
		misuse_handler(function, message, misuse_user);
	if (log_sink != NULL && HSPH_LOG_ERROR >= log_min_level) {
		char line[512];
		snprintf(line, sizeof line, "misuse: %s: %s", function, message);
		log_sink(HSPH_LOG_ERROR, line, log_user);
	}
}

// ---------------------------------------------------------------------------------------------------
// Per-world state

#define MAX_ATTRIBUTE_NAME 48

typedef struct step_callback {
	hsph_step_phase phase;
	hsph_step_fn *fn;
	void *user;
	uint32_t handle;
} step_callback;

// Feedback of a tool, published with a sequence lock so another thread can read it at any time
// without blocking the step: the writer makes `seq` odd, stores the words, makes it even again; a
// reader retries while seq is odd or changed. The payload is kept as 64-bit words stored and loaded
// atomically (relaxed), so there is no data race even on a torn read.
enum { FEEDBACK_WORDS = 8 };

// Entries of the tools' wall tables over [0, h].
#define TOOL_TABLE 64

typedef struct rigid_tool {
	hsph_tool_def def;
	// The tool's wall as seen by a fluid particle at distance d from its surface (tool_tables): its
	// share of the number density (1/m^3) and of the pressure gradient (1/m^4), at d = j h / TOOL_TABLE.
	float wall_density[TOOL_TABLE + 1];
	float wall_gradient[TOOL_TABLE + 1];
	float velocity[3], angular_velocity[3];
	double force[3], torque[3]; // accumulated by the step
	uint64_t seq;
	uint64_t words[FEEDBACK_WORDS];
} rigid_tool;

static void tool_tables(const hsph_world *w, rigid_tool *t);

// A contact found by one chunk: particle, tool, force on the particle (N), contact point (m).
typedef struct tool_contact {
	uint32_t i, tool;
	float f[3], at[3];
} tool_contact;

typedef struct contact_buffer {
	tool_contact *items;
	size_t count, capacity;
	int failed;
	char pad[PARALLEL_CACHE_LINE]; // a chunk's count changes per contact (parallel.h)
} contact_buffer;

typedef struct host_state {
	step_callback *callbacks;
	size_t callback_count, callback_capacity;
	uint32_t next_handle;
	hsph_field_fn *field;
	void *field_user;
	char attribute_names[PARTICLE_MAX_ATTRIBUTES][MAX_ATTRIBUTE_NAME];
	rigid_tool *tools;
	uint32_t tool_count, tool_capacity;
	contact_buffer *contacts;
	int contact_chunks;
} host_state;

static host_state *host_of(hsph_world *w)
{
	if (w->host == NULL)
		w->host = hsph__mem_calloc(1, sizeof(host_state));
	return w->host;
}

void hsph__host_destroy(hsph_world *w)
{
	host_state *h = w->host;
	if (h == NULL)
		return;
	hsph__mem_free(h->callbacks);
	hsph__mem_free(h->tools);
	for (int c = 0; c < h->contact_chunks; ++c)
		hsph__mem_free(h->contacts[c].items);
	hsph__mem_free(h->contacts);
	hsph__mem_free(h);
	w->host = NULL;
}

// Misuse guard of the functions below: a NULL or destroyed world handle.
#define CHECK_HANDLE(w)                                                                      \
	do {                                                                                     \
		if ((w) == NULL || (w)->magic != WORLD_MAGIC) {                                      \
			hsph__host_misuse(__func__, "NULL or destroyed world handle");                    \
			return HSPH_ERROR_INVALID_ARGUMENT;                                              \
		}                                                                                    \
	} while (0)

// ...and calls that change the world's structure, refused during a step and inside callbacks.
#define CHECK_NOT_BUSY(w)                                                                                  \
	do {                                                                                                   \
		if ((w)->in_step || (w)->in_callback) {                                                            \
			hsph__host_misuse(__func__, "not allowed during a step or inside a callback");                  \
			return hsph__world_fail((w), HSPH_ERROR_STATE, "%s is not allowed during a step or a callback", \
			                       __func__);                                                              \
		}                                                                                                  \
	} while (0)

#define OUT_OF_MEMORY(w) hsph__world_fail((w), HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory", __func__)

hsph_result hsph_world_set_task_system(hsph_world *w, hsph_enqueue_fn *enqueue, hsph_finish_fn *finish, int workers,
                                       void *user)
{
	CHECK_HANDLE(w);
	CHECK_NOT_BUSY(w);
	if (enqueue != NULL && (finish == NULL || workers < 1 || workers > 1024))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "hsph_world_set_task_system: finish is NULL or workers = %d is outside [1, 1024]", workers);
	w->exec.enqueue = enqueue;
	w->exec.finish = finish;
	w->exec.user = user;
	if (enqueue != NULL) {
		w->workers = workers;
		w->exec.workers = workers;
	}
	w->lists_valid = 0; // the chunking may have changed
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Callbacks

hsph_result hsph_world_add_step_callback(hsph_world *w, hsph_step_phase phase, hsph_step_fn *fn, void *user,
                                         uint32_t *out_handle)
{
	CHECK_HANDLE(w);
	CHECK_NOT_BUSY(w);
	if (fn == NULL || (phase != HSPH_STEP_PRE && phase != HSPH_STEP_POST))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_add_step_callback: fn is NULL or phase %d is unknown",
		                       (int)phase);
	host_state *h = host_of(w);
	if (h == NULL)
		return OUT_OF_MEMORY(w);
	if (h->callback_count == h->callback_capacity) {
		size_t cap = h->callback_capacity ? 2 * h->callback_capacity : 8;
		step_callback *c = hsph__mem_realloc(h->callbacks, cap * sizeof *c);
		if (c == NULL)
			return OUT_OF_MEMORY(w);
		h->callbacks = c;
		h->callback_capacity = cap;
	}
	step_callback *c = &h->callbacks[h->callback_count++];
	c->phase = phase;
	c->fn = fn;
	c->user = user;
	c->handle = ++h->next_handle;
	if (out_handle)
		*out_handle = c->handle;
	return HSPH_OK;
}

hsph_result hsph_world_remove_step_callback(hsph_world *w, uint32_t handle)
{
	CHECK_HANDLE(w);
	CHECK_NOT_BUSY(w);
	host_state *h = w->host;
	for (size_t k = 0; h && k < h->callback_count; ++k) {
		if (h->callbacks[k].handle == handle) {
			memmove(h->callbacks + k, h->callbacks + k + 1, (h->callback_count - k - 1) * sizeof *h->callbacks);
			h->callback_count--;
			return HSPH_OK;
		}
	}
	return hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "step callback %u is not registered", handle);
}

static void run_callbacks(hsph_world *w, hsph_step_phase phase, double time, double dt)
{
	host_state *h = w->host;
	if (h == NULL || h->callback_count == 0)
		return;
	w->in_callback = 1;
	// A callback cannot add or remove callbacks (CHECK_NOT_BUSY), so the array stays put.
	for (size_t k = 0; k < h->callback_count; ++k)
		if (h->callbacks[k].phase == phase)
			h->callbacks[k].fn(w, phase, time, dt, h->callbacks[k].user);
	w->in_callback = 0;
}

hsph_result hsph_world_set_acceleration_field(hsph_world *w, hsph_field_fn *fn, void *user)
{
	CHECK_HANDLE(w);
	CHECK_NOT_BUSY(w);
	host_state *h = host_of(w);
	if (h == NULL)
		return OUT_OF_MEMORY(w);
	h->field = fn;
	h->field_user = user;
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Attributes and viscosities

hsph_result hsph_world_add_attribute(hsph_world *w, const char *name, float initial, uint32_t *out_index)
{
	CHECK_HANDLE(w);
	CHECK_NOT_BUSY(w);
	if (name == NULL || name[0] == '\0' || strlen(name) >= MAX_ATTRIBUTE_NAME || !isfinite(initial))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "hsph_world_add_attribute: the name must have 1 to %d characters and the initial value be finite",
		                       MAX_ATTRIBUTE_NAME - 1);
	host_state *h = host_of(w);
	if (h == NULL)
		return OUT_OF_MEMORY(w);
	uint32_t found;
	if (hsph_world_find_attribute(w, name, &found) == HSPH_OK)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "attribute \"%s\" exists already (index %u)", name, found);
	particle_store *ps = &w->particles;
	if (ps->attribute_count >= PARTICLE_MAX_ATTRIBUTES)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "attribute \"%s\": a world holds at most %d attributes", name,
		                       PARTICLE_MAX_ATTRIBUTES);
	uint32_t index = ps->attribute_count;
	if (hsph__particles_add_attribute(ps, initial) != 0)
		return OUT_OF_MEMORY(w);
	snprintf(h->attribute_names[index], MAX_ATTRIBUTE_NAME, "%s", name);
	if (out_index)
		*out_index = index;
	return HSPH_OK;
}

hsph_result hsph_world_find_attribute(const hsph_world *w, const char *name, uint32_t *out_index)
{
	if (w == NULL || w->magic != WORLD_MAGIC || name == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const host_state *h = w->host;
	for (uint32_t a = 0; h && a < w->particles.attribute_count; ++a) {
		if (strcmp(h->attribute_names[a], name) == 0) {
			if (out_index)
				*out_index = a;
			return HSPH_OK;
		}
	}
	return HSPH_ERROR_NOT_FOUND;
}

hsph_result hsph_world_attribute_values(hsph_world *w, uint32_t index, float **values, size_t *count)
{
	CHECK_HANDLE(w);
	if (w->in_step)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during a step", __func__);
	if (index >= w->particles.attribute_count || values == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "attribute %u does not exist (the world has %u)", index,
		                       w->particles.attribute_count);
	*values = w->particles.attribute[index];
	if (count)
		*count = w->particles.count;
	return HSPH_OK;
}

hsph_result hsph_world_viscosity_values(hsph_world *w, float **values, size_t *count)
{
	CHECK_HANDLE(w);
	if (w->in_step)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during a step", __func__);
	if (values == NULL)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "hsph_world_viscosity_values: values is NULL");
	*values = w->particles.mu;
	if (count)
		*count = w->particles.count;
	// The caller may write any value: the force pass takes the pair mean from now on.
	w->sph.uniform_viscosity = 0;
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Rigid tools

void hsph_tool_def_init(hsph_tool_def *def, size_t struct_size)
{
	if (def == NULL || struct_size < offsetof(hsph_tool_def, shape))
		return;
	hsph_tool_def d;
	memset(&d, 0, sizeof d);
	d.struct_size = (uint32_t)(struct_size < sizeof d ? struct_size : sizeof d);
	d.internal_cookie = HSPH_DEF_COOKIE;
	d.shape = HSPH_TOOL_SPHERE;
	d.radius = 0.002f;
	d.half_length = 0.005f;
	d.half_extents[0] = d.half_extents[1] = d.half_extents[2] = 0.002f;
	d.orientation[3] = 1.0f;
	d.stiffness = 1.0f;
	memcpy(def, &d, d.struct_size);
}

static int finite_n(const float *v, int n)
{
	for (int k = 0; k < n; ++k)
		if (!isfinite(v[k]))
			return 0;
	return 1;
}

static void normalize_quaternion(float q[4])
{
	float l = sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
	if (l > 0.0f)
		for (int k = 0; k < 4; ++k)
			q[k] /= l;
	else
		q[0] = q[1] = q[2] = 0.0f, q[3] = 1.0f;
}

hsph_result hsph_world_add_tool(hsph_world *w, const hsph_tool_def *def, uint32_t *out_tool)
{
	CHECK_HANDLE(w);
	CHECK_NOT_BUSY(w);
	if (def == NULL || def->internal_cookie != HSPH_DEF_COOKIE || def->struct_size < offsetof(hsph_tool_def, shape))
		return hsph__world_def_misuse(w, __func__, "tool", "hsph_tool_def_init");
	hsph_tool_def d;
	hsph_tool_def_init(&d, sizeof d);
	memcpy(&d, def, def->struct_size < sizeof d ? def->struct_size : sizeof d);
	const char *bad = NULL;
	if (d.shape < HSPH_TOOL_SPHERE || d.shape > HSPH_TOOL_BOX)
		bad = "shape";
	else if (!(d.radius > 0.0f) || !isfinite(d.radius))
		bad = "radius (m, > 0)";
	else if (!(d.half_length >= 0.0f) || !isfinite(d.half_length))
		bad = "half_length (m, >= 0)";
	else if (!(d.half_extents[0] > 0.0f && d.half_extents[1] > 0.0f && d.half_extents[2] > 0.0f) || !finite_n(d.half_extents, 3))
		bad = "half_extents (m, > 0)";
	else if (!finite_n(d.position, 3) || !finite_n(d.orientation, 4))
		bad = "position or orientation (not finite)";
	else if (!(d.stiffness > 0.0f && d.stiffness <= 1000.0f))
		bad = "stiffness (0 to 1000)";
	if (bad)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "tool: %s is invalid", bad);
	normalize_quaternion(d.orientation);
	host_state *h = host_of(w);
	if (h == NULL)
		return OUT_OF_MEMORY(w);
	if (h->tool_count == h->tool_capacity) {
		uint32_t cap = h->tool_capacity ? 2 * h->tool_capacity : 4;
		rigid_tool *t = hsph__mem_realloc(h->tools, cap * sizeof *t);
		if (t == NULL)
			return OUT_OF_MEMORY(w);
		h->tools = t;
		h->tool_capacity = cap;
	}
	rigid_tool *t = &h->tools[h->tool_count];
	memset(t, 0, sizeof *t);
	t->def = d;
	tool_tables(w, t);
	if (out_tool)
		*out_tool = h->tool_count;
	h->tool_count++;
	return HSPH_OK;
}

hsph_result hsph_tool_set_pose(hsph_world *w, uint32_t tool, const float position[3], const float orientation[4],
                               const float velocity[3], const float angular_velocity[3])
{
	CHECK_HANDLE(w);
	if (w->in_step)
		return hsph__world_fail(w, HSPH_ERROR_STATE, "%s is not allowed during a step", __func__);
	host_state *h = w->host;
	if (h == NULL || tool >= h->tool_count)
		return hsph__world_fail(w, HSPH_ERROR_NOT_FOUND, "tool %u does not exist", tool);
	if (position == NULL || !finite_n(position, 3) || (orientation && !finite_n(orientation, 4)) ||
	    (velocity && !finite_n(velocity, 3)) || (angular_velocity && !finite_n(angular_velocity, 3)))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "tool %u: position missing or a value not finite", tool);
	rigid_tool *t = &h->tools[tool];
	memcpy(t->def.position, position, sizeof t->def.position);
	if (orientation) {
		memcpy(t->def.orientation, orientation, sizeof t->def.orientation);
		normalize_quaternion(t->def.orientation);
	}
	for (int a = 0; a < 3; ++a) {
		t->velocity[a] = velocity ? velocity[a] : 0.0f;
		t->angular_velocity[a] = angular_velocity ? angular_velocity[a] : 0.0f;
	}
	return HSPH_OK;
}

hsph_result hsph_tool_get_feedback(const hsph_world *w, uint32_t tool, hsph_tool_feedback *feedback, size_t feedback_size)
{
	if (w == NULL || w->magic != WORLD_MAGIC || feedback == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	const host_state *h = w->host;
	if (h == NULL || tool >= h->tool_count)
		return HSPH_ERROR_NOT_FOUND;
	const rigid_tool *t = &h->tools[tool];
	uint64_t words[FEEDBACK_WORDS];
	for (;;) {
		uint64_t s0 = __atomic_load_n(&t->seq, __ATOMIC_ACQUIRE);
		if (s0 & 1u)
			continue; // a write is under way
		for (int k = 0; k < FEEDBACK_WORDS; ++k)
			words[k] = __atomic_load_n(&t->words[k], __ATOMIC_RELAXED);
		__atomic_thread_fence(__ATOMIC_ACQUIRE);
		if (__atomic_load_n(&t->seq, __ATOMIC_RELAXED) == s0)
			break;
	}
	hsph_tool_feedback f;
	memcpy(f.force, words, 3 * sizeof(double));
	memcpy(f.torque, words + 3, 3 * sizeof(double));
	memcpy(&f.time, words + 6, sizeof(double));
	f.step = words[7];
	memcpy(feedback, &f, feedback_size < sizeof f ? feedback_size : sizeof f);
	return HSPH_OK;
}

static void publish_feedback(rigid_tool *t, double time, uint64_t step)
{
	uint64_t words[FEEDBACK_WORDS];
	memcpy(words, t->force, 3 * sizeof(double));
	memcpy(words + 3, t->torque, 3 * sizeof(double));
	memcpy(words + 6, &time, sizeof(double));
	words[7] = step;
	uint64_t s = __atomic_load_n(&t->seq, __ATOMIC_RELAXED);
	__atomic_store_n(&t->seq, s + 1, __ATOMIC_RELAXED);
	__atomic_thread_fence(__ATOMIC_RELEASE);
	for (int k = 0; k < FEEDBACK_WORDS; ++k)
		__atomic_store_n(&t->words[k], words[k], __ATOMIC_RELAXED);
	__atomic_store_n(&t->seq, s + 2, __ATOMIC_RELEASE);
}

// Rotate v by the unit quaternion q (x, y, z, w); conj = 1 rotates by its inverse.
static void rotate(const float q[4], const float v[3], int conj, float out[3])
{
	float x = conj ? -q[0] : q[0], y = conj ? -q[1] : q[1], z = conj ? -q[2] : q[2], s = q[3];
	// t = 2 q_vec x v; out = v + s t + q_vec x t
	float t[3] = { 2.0f * (y * v[2] - z * v[1]), 2.0f * (z * v[0] - x * v[2]), 2.0f * (x * v[1] - y * v[0]) };
	out[0] = v[0] + s * t[0] + (y * t[2] - z * t[1]);
	out[1] = v[1] + s * t[1] + (z * t[0] - x * t[2]);
	out[2] = v[2] + s * t[2] + (x * t[1] - y * t[0]);
}

// Signed distance (m) from p to the tool's surface and the outward unit normal there.
static float tool_distance(const hsph_tool_def *d, const float p[3], float n[3])
{
	float rel[3] = { p[0] - d->position[0], p[1] - d->position[1], p[2] - d->position[2] };
	if (d->shape == HSPH_TOOL_SPHERE || d->shape == HSPH_TOOL_CAPSULE) {
		if (d->shape == HSPH_TOOL_CAPSULE) {
			float axis[3], ex[3] = { 1.0f, 0.0f, 0.0f };
			rotate(d->orientation, ex, 0, axis);
			float s = rel[0] * axis[0] + rel[1] * axis[1] + rel[2] * axis[2];
			s = s < -d->half_length ? -d->half_length : s > d->half_length ? d->half_length : s;
			for (int a = 0; a < 3; ++a)
				rel[a] -= s * axis[a];
		}
		float r = sqrtf(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]);
		if (r > 0.0f)
			for (int a = 0; a < 3; ++a)
				n[a] = rel[a] / r;
		else
			n[0] = 0.0f, n[1] = 1.0f, n[2] = 0.0f;
		return r - d->radius;
	}
	// Box, in its own frame.
	float u[3], q[3], nl[3] = { 0.0f, 0.0f, 0.0f };
	rotate(d->orientation, rel, 1, u);
	float outside2 = 0.0f, inside = -INFINITY;
	int inside_axis = 0;
	for (int a = 0; a < 3; ++a) {
		q[a] = fabsf(u[a]) - d->half_extents[a];
		if (q[a] > 0.0f) {
			outside2 += q[a] * q[a];
			nl[a] = u[a] > 0.0f ? q[a] : -q[a];
		}
		if (q[a] > inside) {
			inside = q[a];
			inside_axis = a;
		}
	}
	float dist;
	if (outside2 > 0.0f) {
		dist = sqrtf(outside2);
		for (int a = 0; a < 3; ++a)
			nl[a] /= dist;
	} else {
		dist = inside;
		nl[inside_axis] = u[inside_axis] >= 0.0f ? 1.0f : -1.0f;
	}
	rotate(d->orientation, nl, 0, n);
	return dist;
}

static float tool_bound(const hsph_tool_def *d)
{
	if (d->shape == HSPH_TOOL_SPHERE)
		return d->radius;
	if (d->shape == HSPH_TOOL_CAPSULE)
		return d->radius + d->half_length;
	const float *e = d->half_extents;
	return sqrtf(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
}

typedef struct tool_context {
	hsph_world *w;
	host_state *h;
	float contact;          // m: particles closer than this to a tool's surface are pushed out
	float strength;         // m/s^2 at full penetration, before the tool's stiffness
} tool_context;

// Integrals of a kernel over the tool's volume for a particle at distance d from its surface, in
// shells of radius r around the particle: the part of a shell inside the tool has area A(r), and the
// mean of the shell's normal component over that part is c(r):
//   density   H(d) = int_0^h W(r) A(r) dr,
//   gradient  G(d) = int_0^h -W'(r) A(r) c(r) dr        (along the surface normal).
// For a flat wall (a box's face) A = 2 pi r (r - d) and c = (1 + d / r) / 2 for r > d; for a sphere of
// radius R, with D = R + d the distance to its centre, A = pi r (R^2 - (D - r)^2) / D on
// D - R < r < D + R and c = (1 + cos t) / 2, cos t = (D^2 + r^2 - R^2) / (2 D r). A capsule is curved
// in one direction only: half the sphere's deviation from the flat wall (curvature 1 / (2R) instead
// of 1 / R). Simpson's rule on 256 intervals: far below the lattice's own discreteness.
static double shell_integral(const kernel_coeffs *k, int poly6, int gradient, double d, double radius)
{
	const int n = 256;
	double step = k->h / n, sum = 0.0;
	for (int j = 0; j <= n; ++j) {
		double r = j * step, area = 0.0, cosine = 1.0;
		if (radius > 0.0) {
			double D = radius + d;
			if (r > D - radius && r < D + radius && r > 0.0) {
				area = M_PI * r * (radius * radius - (D - r) * (D - r)) / D;
				cosine = (D * D + r * r - radius * radius) / (2.0 * D * r);
			}
		} else if (r > d) {
			area = 2.0 * M_PI * r * (r - d);
			cosine = d / r;
		}
		double f = gradient ? -spiky_dwdr(k, (float)r) * area * 0.5 * (1.0 + cosine)
		                    : density_kernel_w(k, poly6, (float)r) * area;
		sum += f * (j == 0 || j == n ? 1.0 : (j % 2 ? 4.0 : 2.0));
	}
	return sum * step / 3.0;
}

// The same two quantities summed over the lattice sites beyond a flat face, for the particle of the
// first layer (dx/2 from the face): what a resting layer next to a wall is missing.
static void lattice_deficit(const kernel_coeffs *k, int poly6, float dx, double *density, double *gradient)
{
	int reach = (int)ceilf(k->h / dx);
	*density = *gradient = 0.0;
	for (int i = -reach; i <= reach; ++i)
		for (int l = 1; l <= reach; ++l)
			for (int j = -reach; j <= reach; ++j) {
				float r = dx * sqrtf((float)(i * i + l * l + j * j));
				*density += density_kernel_w(k, poly6, r);
				if (r > 0.0f)
					*gradient += -spiky_dwdr(k, r) * (float)l * dx / r;
			}
}

// The tool's wall acts as the fluid it displaces (the mirrored-pressure boundary of docs/coupling.md
// with the volume integrated instead of sampled): it adds H(d) / dx^3 to a nearby particle's number
// density, so that pressure does not drop next to a tool, and pushes with 2 p_i V_i^2 G(d) / dx^3, the
// symmetric pressure pair force with the wall taking the particle's pressure. Both are scaled so that
// a lattice layer dx/2 from a flat face gets exactly the lattice sums it misses.
static void tool_tables(const hsph_world *w, rigid_tool *t)
{
	const kernel_coeffs *k = &w->sph.kern;
	const int poly6 = w->sph.density_kernel == HSPH_DENSITY_POLY6;
	const double dx = w->sph.dx, v0 = dx * dx * dx;
	double lat_density, lat_gradient;
	lattice_deficit(k, poly6, (float)dx, &lat_density, &lat_gradient);
	double scale_density = lat_density * v0 / shell_integral(k, poly6, 0, 0.5 * dx, 0.0);
	double scale_gradient = lat_gradient * v0 / shell_integral(k, poly6, 1, 0.5 * dx, 0.0);
	const double radius = t->def.shape == HSPH_TOOL_BOX ? 0.0 : t->def.radius;
	const double curved = t->def.shape == HSPH_TOOL_SPHERE ? 1.0 : t->def.shape == HSPH_TOOL_CAPSULE ? 0.5 : 0.0;
	for (int j = 0; j <= TOOL_TABLE; ++j) {
		double d = (double)k->h * j / TOOL_TABLE;
		double hd = shell_integral(k, poly6, 0, d, 0.0), gd = shell_integral(k, poly6, 1, d, 0.0);
		if (curved > 0.0) {
			hd += curved * (shell_integral(k, poly6, 0, d, radius) - hd);
			gd += curved * (shell_integral(k, poly6, 1, d, radius) - gd);
		}
		t->wall_density[j] = (float)(scale_density * hd / v0);
		t->wall_gradient[j] = (float)(scale_gradient * gd / v0);
	}
}

static float table_at(const float *table, float d, float inv_step)
{
	float u = (d > 0.0f ? d : 0.0f) * inv_step;
	if (!(u < (float)TOOL_TABLE))
		return 0.0f;
	int j = (int)u;
	float t = u - (float)j;
	return table[j] + t * (table[j + 1] - table[j]);
}

// Squared radius around a tool's position beyond which no point is within `reach` of its surface.
static float tool_reach2(const hsph_tool_def *d, float reach)
{
	float bound = tool_bound(d) + reach;
	return bound * bound;
}

// Is p closer than `reach` to the tool's surface? Then its distance (negative inside) and the outward
// normal there.
static int near_tool(const hsph_tool_def *d, const float p[3], float bound2, float reach, float n[3], float *dist)
{
	float dx = p[0] - d->position[0], dy = p[1] - d->position[1], dz = p[2] - d->position[2];
	if (dx * dx + dy * dy + dz * dz > bound2)
		return 0;
	*dist = tool_distance(d, p, n);
	return *dist < reach;
}

static void tool_density_range(void *context, size_t begin, size_t end, int chunk)
{
	(void)chunk;
	hsph_world *w = context;
	const host_state *h = w->host;
	particle_store *ps = &w->particles;
	const float reach = w->sph.h, inv_step = (float)TOOL_TABLE / w->sph.h;
	for (uint32_t k = 0; k < h->tool_count; ++k) {
		const hsph_tool_def *d = &h->tools[k].def;
		float bound2 = tool_reach2(d, reach);
		for (size_t i = begin; i < end; ++i) {
			float p[3] = { ps->x[i], ps->y[i], ps->z[i] }, n[3], dist;
			if (near_tool(d, p, bound2, reach, n, &dist))
				ps->wall_delta[i] += table_at(h->tools[k].wall_density, dist, inv_step);
		}
	}
}

hsph_result hsph__host_prepare_density(hsph_world *w)
{
	host_state *h = w->host;
	if (h == NULL || h->tool_count == 0 || w->particles.count == 0)
		return HSPH_OK;
	particle_store *ps = &w->particles;
	// The coupling (run just before) has written every particle's share when it set coupling_density;
	// otherwise the array holds an old step's values.
	if (!w->coupling_density)
		memset(ps->wall_delta, 0, ps->count * sizeof *ps->wall_delta);
	hsph__parallel_for(&w->exec, ps->count, tool_density_range, w);
	w->coupling_density = 1;
	return HSPH_OK;
}

// A particle at distance d < h from a tool's surface gets the mirrored pressure
// 2 p_i V_i^2 G(d) / dx^3 along the surface normal (tool_tables) and, closer than c = dx / 2 (where a
// resting fluid layer sits), the penalty acceleration stiffness * (k / h) * ((c - d) / c)^2 that keeps
// it out; the fluid exerts minus the force on the tool at the surface point.
static void tool_range(void *context, size_t begin, size_t end, int chunk)
{
	tool_context *tc = context;
	hsph_world *w = tc->w;
	host_state *h = tc->h;
	particle_store *ps = &w->particles;
	contact_buffer *cb = &h->contacts[chunk];
	cb->count = 0;
	cb->failed = 0;
	const float reach = w->sph.h, inv_step = (float)TOOL_TABLE / w->sph.h;
	for (uint32_t k = 0; k < h->tool_count; ++k) {
		const hsph_tool_def *d = &h->tools[k].def;
		float bound2 = tool_reach2(d, reach);
		for (size_t i = begin; i < end; ++i) {
			float p[3] = { ps->x[i], ps->y[i], ps->z[i] }, n[3], dist;
			if (!near_tool(d, p, bound2, reach, n, &dist))
				continue;
			float m = w->sph.phase_mass[ps->phase[i]];
			float radial = 2.0f * w->gradient_scale * ps->p[i] * ps->vol[i] * ps->vol[i] * table_at(h->tools[k].wall_gradient, dist, inv_step);
			if (dist < tc->contact) {
				float depth = (tc->contact - dist) / tc->contact;
				radial += m * d->stiffness * tc->strength * depth * depth;
			}
			if (!(radial > 0.0f))
				continue; // at zero pressure beyond the contact distance: nothing to exchange
			if (cb->count == cb->capacity) {
				size_t cap = cb->capacity ? 2 * cb->capacity : 256;
				tool_contact *c = hsph__mem_realloc(cb->items, cap * sizeof *c);
				if (c == NULL) {
					cb->failed = 1;
					return;
				}
				cb->items = c;
				cb->capacity = cap;
			}
			tool_contact *c = &cb->items[cb->count++];
			c->i = (uint32_t)i;
			c->tool = k;
			for (int ax = 0; ax < 3; ++ax) {
				c->f[ax] = radial * n[ax];
				c->at[ax] = p[ax] - dist * n[ax];
			}
		}
	}
}

static hsph_result tool_forces(hsph_world *w, host_state *h, float *a_max)
{
	int chunks = hsph__parallel_chunk_count(w->particles.count, w->workers);
	if (chunks != h->contact_chunks) {
		for (int c = 0; c < h->contact_chunks; ++c)
			hsph__mem_free(h->contacts[c].items);
		hsph__mem_free(h->contacts);
		h->contact_chunks = 0;
		h->contacts = hsph__mem_calloc((size_t)chunks, sizeof *h->contacts);
		if (h->contacts == NULL)
			return OUT_OF_MEMORY(w);
		h->contact_chunks = chunks;
	}
	tool_context tc = { w, h, 0.5f * w->sph.dx, w->sph.stiffness / w->sph.h };
	hsph__parallel_for(&w->exec, w->particles.count, tool_range, &tc);
	for (uint32_t k = 0; k < h->tool_count; ++k) {
		rigid_tool *t = &h->tools[k];
		memset(t->force, 0, sizeof t->force);
		memset(t->torque, 0, sizeof t->torque);
	}
	// In chunk order, i.e. particle order: the same sums for any thread count.
	particle_store *ps = &w->particles;
	float a2 = *a_max * *a_max;
	for (int c = 0; c < chunks; ++c) {
		const contact_buffer *cb = &h->contacts[c];
		if (cb->failed)
			return OUT_OF_MEMORY(w);
		for (size_t k = 0; k < cb->count; ++k) {
			const tool_contact *ct = &cb->items[k];
			uint32_t i = ct->i;
			float inv_m = w->sph.phase_inv_mass[ps->phase[i]];
			ps->ax[i] += ct->f[0] * inv_m;
			ps->ay[i] += ct->f[1] * inv_m;
			ps->az[i] += ct->f[2] * inv_m;
			float q = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
			a2 = q > a2 ? q : a2;
			rigid_tool *t = &h->tools[ct->tool];
			double r[3] = { (double)ct->at[0] - t->def.position[0], (double)ct->at[1] - t->def.position[1],
			                (double)ct->at[2] - t->def.position[2] };
			double f[3] = { -(double)ct->f[0], -(double)ct->f[1], -(double)ct->f[2] };
			for (int a = 0; a < 3; ++a)
				t->force[a] += f[a];
			t->torque[0] += r[1] * f[2] - r[2] * f[1];
			t->torque[1] += r[2] * f[0] - r[0] * f[2];
			t->torque[2] += r[0] * f[1] - r[1] * f[0];
		}
	}
	*a_max = sqrtf(a2);
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Step hooks

hsph_result hsph__host_pre_step(hsph_world *w, double time, double dt)
{
	run_callbacks(w, HSPH_STEP_PRE, time, dt);
	return HSPH_OK;
}

hsph_result hsph__host_forces(hsph_world *w, float *a_max)
{
	host_state *h = w->host;
	if (h == NULL || w->particles.count == 0)
		return HSPH_OK;
	particle_store *ps = &w->particles;
	if (h->field != NULL) {
		hsph_field_batch batch = { ps->count, ps->x, ps->y, ps->z, ps->vx, ps->vy, ps->vz, ps->id,
		                           ps->ax, ps->ay, ps->az, w->time };
		h->field(&batch, h->field_user);
		float a2 = *a_max * *a_max;
		for (size_t i = 0; i < ps->count; ++i) {
			float q = ps->ax[i] * ps->ax[i] + ps->ay[i] * ps->ay[i] + ps->az[i] * ps->az[i];
			if (!isfinite(q))
				return hsph__world_fail(w, HSPH_ERROR_UNSTABLE,
				                       "the host's acceleration field gave particle id %u a non-finite acceleration", ps->id[i]);
			a2 = q > a2 ? q : a2;
		}
		*a_max = sqrtf(a2);
	}
	if (h->tool_count > 0)
		return tool_forces(w, h, a_max);
	return HSPH_OK;
}

hsph_result hsph__host_post_step(hsph_world *w, double time, double dt)
{
	host_state *h = w->host;
	if (h == NULL)
		return HSPH_OK;
	for (uint32_t k = 0; k < h->tool_count; ++k)
		publish_feedback(&h->tools[k], time + dt, w->step_count);
	run_callbacks(w, HSPH_STEP_POST, time, dt);
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Queries

hsph_result hsph_world_query_box(const hsph_world *w, const float min[3], const float max[3], uint32_t *ids,
                                 size_t capacity, size_t *out_count)
{
	if (w == NULL || w->magic != WORLD_MAGIC || min == NULL || max == NULL || out_count == NULL ||
	    (ids == NULL && capacity > 0))
		return HSPH_ERROR_INVALID_ARGUMENT;
	const particle_store *ps = &w->particles;
	size_t n = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		if (ps->x[i] < min[0] || ps->x[i] > max[0] || ps->y[i] < min[1] || ps->y[i] > max[1] || ps->z[i] < min[2] ||
		    ps->z[i] > max[2])
			continue;
		if (n < capacity)
			ids[n] = ps->id[i];
		++n;
	}
	*out_count = n;
	return HSPH_OK;
}

hsph_result hsph_world_phase_summary(const hsph_world *w, uint32_t phase, hsph_phase_summary *summary,
                                     size_t summary_size)
{
	if (w == NULL || w->magic != WORLD_MAGIC || summary == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (phase >= w->sph.phase_count)
		return HSPH_ERROR_NOT_FOUND;
	const particle_store *ps = &w->particles;
	hsph_phase_summary s;
	memset(&s, 0, sizeof s);
	for (size_t i = 0; i < ps->count; ++i) {
		if (ps->phase[i] != phase)
			continue;
		s.particles++;
		s.mean_position[0] += ps->x[i];
		s.mean_position[1] += ps->y[i];
		s.mean_position[2] += ps->z[i];
	}
	if (s.particles > 0)
		for (int a = 0; a < 3; ++a)
			s.mean_position[a] /= (double)s.particles;
	s.volume = (double)s.particles * w->sph.volume;
	s.mass = (double)s.particles * w->sph.phase_mass[phase];
	memcpy(summary, &s, summary_size < sizeof s ? summary_size : sizeof s);
	return HSPH_OK;
}

// Is any fluid particle within `reach` of q? Uses the grid when it is sorted, else looks at all.
static int fluid_near(const hsph_world *w, const float q[3], float reach)
{
	const particle_store *ps = &w->particles;
	float r2 = reach * reach;
	if (w->lists_valid && reach + w->max_displacement <= 2.0f * w->grid.cell) {
		index_range ranges[GRID_MAX_RANGES];
		int nr = hsph__grid_ranges(&w->grid, q, reach + w->max_displacement, ranges);
		for (int r = 0; r < nr; ++r)
			for (uint32_t i = ranges[r].begin; i < ranges[r].end; ++i) {
				float dx = ps->x[i] - q[0], dy = ps->y[i] - q[1], dz = ps->z[i] - q[2];
				if (dx * dx + dy * dy + dz * dz < r2)
					return 1;
			}
		return 0;
	}
	for (size_t i = 0; i < ps->count; ++i) {
		float dx = ps->x[i] - q[0], dy = ps->y[i] - q[1], dz = ps->z[i] - q[2];
		if (dx * dx + dy * dy + dz * dz < r2)
			return 1;
	}
	return 0;
}

hsph_result hsph_mesh_wetted_area(const hsph_world *w, hsph_mesh_id mesh, float reach, double *out_area,
                                  double *out_total_area)
{
	if (w == NULL || w->magic != WORLD_MAGIC || out_area == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (mesh.index == 0 || mesh.index > w->mesh_count || mesh.generation != w->world_generation)
		return HSPH_ERROR_NOT_FOUND;
	if (!(reach >= 0.0f) || !isfinite(reach))
		return HSPH_ERROR_INVALID_ARGUMENT;
	if (reach == 0.0f)
		reach = 0.5f * w->sph.h;
	const fem_mesh *m = w->meshes[mesh.index - 1];
	double wet = 0.0, total = 0.0;
	for (uint32_t t = 0; t < m->triangle_count; ++t) {
		const uint32_t *tri = m->triangles + 3 * (size_t)t;
		const double *p[3] = { m->x + 3 * (size_t)tri[0], m->x + 3 * (size_t)tri[1], m->x + 3 * (size_t)tri[2] };
		double e1[3], e2[3];
		for (int a = 0; a < 3; ++a) {
			e1[a] = p[1][a] - p[0][a];
			e2[a] = p[2][a] - p[0][a];
		}
		double c[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0] };
		double area = 0.5 * sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
		total += area;
		int touched = 0;
		for (int k = 0; k < 4 && !touched; ++k) {
			float q[3];
			for (int a = 0; a < 3; ++a)
				q[a] = (float)(k < 3 ? p[k][a] : (p[0][a] + p[1][a] + p[2][a]) / 3.0);
			touched = fluid_near(w, q, reach);
		}
		if (touched)
			wet += area;
	}
	*out_area = wet;
	if (out_total_area)
		*out_total_area = total;
	return HSPH_OK;
}

// ---------------------------------------------------------------------------------------------------
// Allocator: recorded here; the library's allocations go through hsph_alloc_* (alloc.h).

static hsph_allocator allocator;

hsph_result hsph_set_allocator(const hsph_allocator *a)
{
	if (a == NULL) {
		memset(&allocator, 0, sizeof allocator);
		return HSPH_OK;
	}
	if (a->alloc == NULL || a->realloc == NULL || a->free == NULL) {
		hsph__host_misuse(__func__, "alloc, realloc and free must all be set (or pass NULL)");
		return HSPH_ERROR_INVALID_ARGUMENT;
	}
	allocator = *a;
	return HSPH_OK;
}

void *hsph__mem_alloc(size_t size)
{
	if (size == 0)
		size = 1; // one answer for every allocator: a unique pointer
	return allocator.alloc ? allocator.alloc(size, allocator.user) : malloc(size);
}

void *hsph__mem_calloc(size_t count, size_t size)
{
	if (size != 0 && count > SIZE_MAX / size)
		return NULL;
	size_t bytes = count * size;
	void *p = hsph__mem_alloc(bytes);
	if (p != NULL)
		memset(p, 0, bytes ? bytes : 1);
	return p;
}

void *hsph__mem_realloc(void *ptr, size_t size)
{
	if (size == 0)
		size = 1;
	return allocator.realloc ? allocator.realloc(ptr, size, allocator.user) : realloc(ptr, size);
}

int hsph__mem_reserve_u32(uint32_t **data, size_t *capacity, size_t needed)
{
	return hsph__mem_reserve_u32_within(data, capacity, needed, SIZE_MAX);
}

int hsph__mem_reserve_u32_within(uint32_t **data, size_t *capacity, size_t needed, size_t most)
{
	if (needed <= *capacity)
		return 1;
	size_t cap = *capacity ? *capacity : 1024;
	while (cap < needed)
		cap *= 2;
	if (cap > most && needed <= most)
		cap = most;
	uint32_t *grown = hsph__mem_realloc(*data, cap * sizeof *grown);
	if (grown == NULL)
		return 0;
	*data = grown;
	*capacity = cap;
	return 1;
}

void hsph__mem_free(void *ptr)
{
	if (ptr == NULL)
		return;
	if (allocator.free)
		allocator.free(ptr, allocator.user);
	else
		free(ptr);
}
