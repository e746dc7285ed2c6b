// Sources and sinks of fluid (include/hemosph/sources.h, docs/sources.md): emitters, outlets and
// suction tools, stepped by the world at the end of each step, and the per-phase volume bookkeeping.
//
// Everything here runs serially and visits the particles in storage order, which is the same for any
// thread count; where an order matters (which particles a suction tool takes first) it is by distance
// and then by id, never by index. So the particles stay bitwise identical for any thread count.
//
// Each object scans all particles once per step. That is O(N) against the O(N x neighbours) of the
// SPH passes, a few per cent of a step at the sizes we run, and it needs no neighbour grid that is
// only sorted at list rebuilds.
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/sources.h"
#include "base/alloc.h"
#include "world/params.h"
#include "sources/sources.h"
#include "fluid/neighbours.h"

#define NAME_SIZE 64
// No emitted particle comes closer than this to another (in spacings): far enough that the pair's
// pressure stays moderate (a lattice neighbour is 1 dx away), near enough that a layer is not held
// back by a particle that has almost left.
#define EMIT_MIN_DISTANCE 0.55f
// Depth of the inflow buffer downstream of an emitter's disc, in spacings (inflow_buffer).
#define EMIT_BUFFER_LAYERS 2.0f
// A blocked emitter owes at most this many layers; the rest is given up (dropped_volume) rather than
// released as a burst when the disc clears.
#define OWED_CAP_LAYERS 2.0
// Lattice sites of one disc, a guard against a radius of many spacings filling memory.
#define MAX_LAYER_SITES (1u << 20)
#define PI 3.14159265358979323846

typedef struct source_set source_set;

typedef struct emitter {
	char name[NAME_SIZE];
	hsph_emitter_def def;  // copied; direction normalised
	float *sites;          // 3 * site_count: the lattice over the disc, inside the domain
	uint32_t site_count;
	double layer_volume;   // site_count * V0, m^3
	double period;         // s; one heart beat (pulsatile)
	double diastolic_rate; // m^3/s (pulsatile)
	double owed, target, dropped; // m^3
	uint64_t emitted, blocked, last_step;
	double rate_now, speed_now;
} emitter;

typedef struct outlet {
	char name[NAME_SIZE];
	hsph_outlet_def def;
	uint64_t removed[HSPH_MAX_PHASES];
	uint64_t last_step[HSPH_MAX_PHASES];
} outlet;

typedef struct suction_tool {
	char name[NAME_SIZE];
	hsph_suction_def def;  // copied; influence_radius resolved
	float position[3], velocity[3]; // pose at the end of the last step (or the host's for the next)
	int host_pose;         // the host has set a pose: the built-in motion is off
	int active;
	double carry;          // unused budget, m^3, <= V0
	uint64_t removed[HSPH_MAX_PHASES];
	uint64_t last_step[HSPH_MAX_PHASES];
	double force[3];       // N, last step
	uint32_t drawn;        // particles within the influence radius, last step
} suction_tool;

// A particle inside a suction tool, in the order it is taken.
typedef struct suction_candidate {
	float d2;
	uint32_t id;
	uint32_t index;
} suction_candidate;

struct source_set {
	emitter *emitters;
	uint32_t emitter_count;
	size_t emitter_capacity;
	outlet *outlets;
	uint32_t outlet_count;
	size_t outlet_capacity;
	suction_tool *tools;
	uint32_t tool_count;
	size_t tool_capacity;

	uint8_t *remove;        // per particle, this step
	size_t remove_capacity;
	suction_candidate *candidates;
	size_t candidate_capacity;
	uint32_t *nearby;       // particle indices near an emitter's disc
	size_t nearby_capacity;
};

// ---------------------------------------------------------------------------------------------------
// Small helpers

static int finite3(const float v[3])
{
	return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

// `index`: the 1-based index of the object's id (id.h).
static void copy_name(char out[NAME_SIZE], const char *name, const char *kind, uint32_t index)
{
	if (name && *name)
		snprintf(out, NAME_SIZE, "%s %s", kind, name);
	else
		snprintf(out, NAME_SIZE, "%s #%u", kind, index);
}

static int inside_domain(const hsph_world *w, const float p[3])
{
	const float *lo = w->def.domain_min, *hi = w->def.domain_max;
	return p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1] && p[2] >= lo[2] && p[2] <= hi[2];
}

static double particle_volume(const hsph_world *w)
{
	return (double)w->sph.volume;
}

static source_set *get_set(hsph_world *w)
{
	if (w->sources == NULL)
		w->sources = hsph__mem_calloc(1, sizeof *w->sources);
	return w->sources;
}

// ---------------------------------------------------------------------------------------------------
// Emitters

// Volume a pulsatile emitter has given `tau` seconds into a cycle (integral of the waveform).
static double cycle_volume(const emitter *e, double tau)
{
	const hsph_emitter_def *d = &e->def;
	double systole = d->systolic_fraction * e->period, extra = (d->systolic_ratio - 1.0) * e->diastolic_rate;
	if (tau < systole)
		return e->diastolic_rate * tau + extra * systole / PI * (1.0 - cos(PI * tau / systole));
	return e->diastolic_rate * tau + extra * 2.0 * systole / PI;
}

// Volume the emitter owes in total from its start to time t, m^3.
static double volume_until(const emitter *e, double t)
{
	const hsph_emitter_def *d = &e->def;
	if (t <= d->start_time)
		return 0.0;
	if (t > d->stop_time)
		t = d->stop_time;
	double s = t - d->start_time;
	if (d->waveform == HSPH_WAVEFORM_FIXED)
		return (double)d->rate * s;
	double cycles = floor(s / e->period);
	return cycles * (double)d->rate * e->period + cycle_volume(e, s - cycles * e->period);
}

// Volume rate at time t, m^3/s.
static double rate_at(const emitter *e, double t)
{
	const hsph_emitter_def *d = &e->def;
	if (t < d->start_time || t >= d->stop_time)
		return 0.0;
	if (d->waveform == HSPH_WAVEFORM_FIXED)
		return d->rate;
	double s = t - d->start_time;
	double tau = s - floor(s / e->period) * e->period, systole = d->systolic_fraction * e->period;
	double rate = e->diastolic_rate;
	if (tau < systole)
		rate += (d->systolic_ratio - 1.0) * e->diastolic_rate * sin(PI * tau / systole);
	return rate;
}

// The square lattice of spacing dx over the disc, in the plane normal to the direction, centre
// included; sites outside the domain are left out.
static hsph_result build_sites(hsph_world *w, emitter *e)
{
	const float *d = e->def.direction, *c = e->def.center;
	// In-plane axes: u normal to d and to the coordinate axis least aligned with d, v = d x u.
	int least = 0;
	for (int a = 1; a < 3; ++a)
		if (fabsf(d[a]) < fabsf(d[least]))
			least = a;
	float axis[3] = { 0.0f, 0.0f, 0.0f };
	axis[least] = 1.0f;
	float u[3] = { d[1] * axis[2] - d[2] * axis[1], d[2] * axis[0] - d[0] * axis[2], d[0] * axis[1] - d[1] * axis[0] };
	float un = sqrtf(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
	for (int a = 0; a < 3; ++a)
		u[a] /= un;
	float v[3] = { d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0] };

	const float dx = w->sph.dx, radius = e->def.radius;
	double reach = floor((double)radius / dx + 1e-6);
	double span = 2.0 * reach + 1.0;
	if (span * span > (double)MAX_LAYER_SITES)
		return hsph__world_fail(w, HSPH_ERROR_LIMIT, "%s: radius = %g m is %.0f spacings; at most %u lattice sites per layer",
		                       e->name, (double)radius, reach, MAX_LAYER_SITES);
	int m = (int)reach;
	e->sites = hsph__mem_alloc((size_t)(span * span) * 3 * sizeof *e->sites);
	if (e->sites == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory for the disc lattice", e->name);
	// A site exactly on the rim counts: r^2 <= R^2 with a relative tolerance for R = n dx.
	double r2max = (double)radius * radius * (1.0 + 1e-6);
	uint32_t n = 0;
	for (int j = -m; j <= m; ++j)
		for (int i = -m; i <= m; ++i) {
			double r2 = ((double)i * i + (double)j * j) * dx * dx;
			if (r2 > r2max)
				continue;
			float p[3];
			for (int a = 0; a < 3; ++a)
				p[a] = c[a] + dx * ((float)i * u[a] + (float)j * v[a]);
			if (!inside_domain(w, p))
				continue;
			memcpy(e->sites + 3 * n, p, sizeof p);
			++n;
		}
	if (n == 0) {
		hsph__mem_free(e->sites);
		e->sites = NULL;
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: no lattice site of the disc lies inside the domain",
		                       e->name);
	}
	e->site_count = n;
	e->layer_volume = (double)n * particle_volume(w);
	return HSPH_OK;
}

hsph_result hsph_world_add_emitter(hsph_world *w, const hsph_emitter_def *def, hsph_emitter_id *out_id)
{
	GUARD_MUTABLE(w);
	GUARD_DEF(w, def, offsetof(hsph_emitter_def, center), "emitter", "hsph_emitter_def_init");
	hsph_result r;
	source_set *set = get_set(w);
	if (set == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the sources");
	emitter e;
	memset(&e, 0, sizeof e);
	hsph_emitter_def_init(&e.def, sizeof e.def);
	memcpy(&e.def, def, def->struct_size < sizeof e.def ? def->struct_size : sizeof e.def);
	e.def.struct_size = sizeof e.def;
	copy_name(e.name, def->name, "emitter", set->emitter_count + 1);
	e.def.name = NULL; // the host's string may not outlive this call
	const hsph_emitter_def *d = &e.def;
	const char *n = e.name;
	if (!finite3(d->center) || !inside_domain(w, d->center))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: center = (%g, %g, %g) m is not finite or outside the domain",
		                       n, (double)d->center[0], (double)d->center[1], (double)d->center[2]);
	float len = finite3(d->direction) ? sqrtf(d->direction[0] * d->direction[0] + d->direction[1] * d->direction[1] +
	                                          d->direction[2] * d->direction[2])
	                                  : NAN;
	if (!(len > 1e-20f && isfinite(len)))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: direction = (%g, %g, %g) is not a finite non-zero vector",
		                       n, (double)d->direction[0], (double)d->direction[1], (double)d->direction[2]);
	for (int a = 0; a < 3; ++a)
		e.def.direction[a] /= len;
	if ((r = hsph__param_check_world(w, n, HSPH_PARAM_EMITTER_RADIUS, d->radius)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, n, HSPH_PARAM_EMITTER_RATE, d->rate)) != HSPH_OK)
		return r;
	if (d->waveform != HSPH_WAVEFORM_FIXED && d->waveform != HSPH_WAVEFORM_PULSATILE)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: waveform = %d is not a hsph_emitter_waveform", n,
		                       (int)d->waveform);
	if ((r = hsph__param_check_world(w, n, HSPH_PARAM_EMITTER_HEART_RATE, d->heart_rate)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, n, HSPH_PARAM_EMITTER_SYSTOLIC_RATIO, d->systolic_ratio)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, n, HSPH_PARAM_EMITTER_SYSTOLIC_FRACTION, d->systolic_fraction)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, n, HSPH_PARAM_EMITTER_SPEED, d->speed)) != HSPH_OK)
		return r;
	if (!(fabs(d->start_time) < HSPH_NEVER))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: start_time = %g s is not a finite time", n, d->start_time);
	if (!(d->stop_time > d->start_time && d->stop_time <= HSPH_NEVER))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "%s: stop_time = %g s must be after start_time = %g s and at most HSPH_NEVER (1e30)", n,
		                       d->stop_time, d->start_time);
	if (d->phase >= w->sph.phase_count)
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: phase %u does not exist (the world has %u phases)", n,
		                       d->phase, w->sph.phase_count);
	e.period = 60.0 / d->heart_rate;
	e.diastolic_rate = d->rate / (1.0 + (d->systolic_ratio - 1.0) * 2.0 * d->systolic_fraction / PI);
	emitter *emitters = hsph__array_grow(set->emitters, &set->emitter_capacity, (size_t)set->emitter_count + 1, sizeof *set->emitters, 64);
	if (emitters == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory", n);
	set->emitters = emitters;
	r = build_sites(w, &e);
	if (r != HSPH_OK)
		return r;
	if (out_id)
		*out_id = WORLD_ID(hsph_emitter_id, w, set->emitter_count);
	set->emitters[set->emitter_count++] = e;
	return HSPH_OK;
}

// Room for a whole layer: a world at max_particles (or out of memory) emits nothing and the volume
// stays owed, rather than failing a step that has already moved the fluid. The message reserve leaves
// is not an error of the host's last call, so the previous one is kept.
static int reserve_layer(hsph_world *w, const emitter *e)
{
	char saved[WORLD_ERROR_SIZE];
	memcpy(saved, w->last_error, sizeof saved);
	if (hsph__world_reserve_particles(w, e->site_count) == HSPH_OK)
		return 1;
	memcpy(w->last_error, saved, sizeof saved);
	return 0;
}

// Emit for the step [t0, t0 + dt]: add the volume owed, and when half a layer is owed, place a
// particle on every free site.
// The inflow buffer: while the emitter runs, every particle within EMIT_BUFFER_LAYERS spacings
// downstream of the disc (and inside its radius) moves at the exit velocity, as the inlet zone of an
// SPH channel does. Without it a layer pushed into a full vessel lands 0.55 spacings from the fluid
// ahead and the density spike shakes the whole column (measured in vessel_flow.ini: rms speed 0.7 to
// 1.0 m/s for a mean inflow of 0.2 m/s); with it the buffer pushes the column like a piston and the
// next layer finds room.
static void inflow_buffer(hsph_world *w, const emitter *e, double t0, double t1)
{
	const hsph_emitter_def *d = &e->def;
	if (!(t1 > d->start_time && t0 < d->stop_time) || !(e->speed_now > 0.0))
		return;
	particle_store *ps = &w->particles;
	const float *c = d->center, *n = d->direction;
	const float depth = EMIT_BUFFER_LAYERS * w->sph.dx, r2max = d->radius * d->radius;
	const float v = (float)e->speed_now;
	for (size_t i = 0; i < ps->count; ++i) {
		float rel[3] = { ps->x[i] - c[0], ps->y[i] - c[1], ps->z[i] - c[2] };
		float along = rel[0] * n[0] + rel[1] * n[1] + rel[2] * n[2];
		if (along < -0.5f * w->sph.dx || along > depth)
			continue;
		float r2 = rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2] - along * along;
		if (r2 > r2max)
			continue;
		ps->vx[i] = ps->vhx[i] = v * n[0];
		ps->vy[i] = ps->vhy[i] = v * n[1];
		ps->vz[i] = ps->vhz[i] = v * n[2];
		ps->flags[i] |= PARTICLE_FRESH;
	}
}

static void emitter_step(hsph_world *w, source_set *set, emitter *e, double t0, double dt)
{
	particle_store *ps = &w->particles;
	const double t1 = t0 + dt, v0 = particle_volume(w);
	const float dx = w->sph.dx;
	double add = volume_until(e, t1) - volume_until(e, t0);
	if (add > 0.0) {
		e->owed += add;
		e->target += add;
	}
	e->rate_now = rate_at(e, t1);
	// The default speed carries a layer one spacing in the time the rate fills it.
	double flow = e->rate_now > 0.0 ? e->rate_now : (double)e->def.rate;
	e->speed_now = e->def.speed > 0.0f ? (double)e->def.speed : flow * dx / e->layer_volume;
	e->last_step = 0;
	// A layer is due once half of it is owed: rounding to the nearest layer keeps the emitted volume
	// within half a layer of the integral of the rate, either way, also when the emitter stops.
	const double due = 0.5 * e->layer_volume;
	if (e->owed >= due && e->speed_now > 0.0 && flow > 0.0 && reserve_layer(w, e)) {
		// The layer became due during the step, (owed - due) / rate ago: it has travelled that long
		// already (at most one step). This keeps the layers dx apart rather than up to a step's travel.
		double offset = e->speed_now * (e->owed - due) / flow;
		double max_offset = e->speed_now * dt;
		float shift = (float)(offset < max_offset ? offset : max_offset);
		const float *d = e->def.direction, *c = e->def.center;
		float vel[3] = { (float)e->speed_now * d[0], (float)e->speed_now * d[1], (float)e->speed_now * d[2] };
		// Particles that could be within the minimum distance of a site.
		const float min_d = EMIT_MIN_DISTANCE * dx, min_d2 = min_d * min_d;
		float reach = e->def.radius + shift + min_d + 1e-3f * dx;
		float reach2 = reach * reach;
		size_t nearby = 0;
		int out_of_memory = 0;
		for (size_t i = 0; i < ps->count && !out_of_memory; ++i) {
			float ex = ps->x[i] - c[0], ey = ps->y[i] - c[1], ez = ps->z[i] - c[2];
			if (ex * ex + ey * ey + ez * ez > reach2)
				continue;
			uint32_t *grown = hsph__array_grow(set->nearby, &set->nearby_capacity, nearby + 1, sizeof *set->nearby, 64);
			if (grown == NULL) {
				out_of_memory = 1; // the sites cannot be checked: emit nothing, the volume stays owed
				continue;
			}
			set->nearby = grown;
			set->nearby[nearby++] = (uint32_t)i;
		}
		uint64_t placed = 0;
		for (uint32_t s = 0; s < e->site_count && !out_of_memory; ++s) {
			float p[3];
			for (int a = 0; a < 3; ++a)
				p[a] = e->sites[3 * s + a] + shift * d[a];
			int free_site = inside_domain(w, p);
			for (size_t k = 0; k < nearby && free_site; ++k) {
				size_t i = set->nearby[k];
				float ex = ps->x[i] - p[0], ey = ps->y[i] - p[1], ez = ps->z[i] - p[2];
				free_site = ex * ex + ey * ey + ez * ez >= min_d2;
			}
			if (!free_site) {
				e->blocked++;
				continue;
			}
			hsph__world_append_particle(w, p[0], p[1], p[2], vel[0], vel[1], vel[2], e->def.phase);
			++placed;
		}
		e->owed -= (double)placed * v0;
		e->emitted += placed;
		e->last_step = placed;
		w->ledger[e->def.phase].emitted += placed;
	}
	double cap = OWED_CAP_LAYERS * e->layer_volume;
	if (e->owed > cap) {
		e->dropped += e->owed - cap;
		e->owed = cap;
	}
	inflow_buffer(w, e, t0, t1);
}

// ---------------------------------------------------------------------------------------------------
// Outlets

hsph_result hsph_world_add_outlet(hsph_world *w, const hsph_outlet_def *def, hsph_outlet_id *out_id)
{
	GUARD_MUTABLE(w);
	GUARD_DEF(w, def, offsetof(hsph_outlet_def, shape), "outlet", "hsph_outlet_def_init");
	hsph_result r;
	source_set *set = get_set(w);
	if (set == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the sources");
	outlet o;
	memset(&o, 0, sizeof o);
	hsph_outlet_def_init(&o.def, sizeof o.def);
	memcpy(&o.def, def, def->struct_size < sizeof o.def ? def->struct_size : sizeof o.def);
	o.def.struct_size = sizeof o.def;
	copy_name(o.name, def->name, "outlet", set->outlet_count + 1);
	o.def.name = NULL;
	const hsph_outlet_def *d = &o.def;
	if (d->shape == HSPH_OUTLET_BOX) {
		if (!finite3(d->min) || !finite3(d->max))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: box corner is not finite", o.name);
		for (int a = 0; a < 3; ++a)
			if (!(d->max[a] >= d->min[a]))
				return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: max[%d] = %g m is below min[%d] = %g m", o.name,
				                       a, (double)d->max[a], a, (double)d->min[a]);
	} else if (d->shape == HSPH_OUTLET_SPHERE) {
		if (!finite3(d->center))
			return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: center = (%g, %g, %g) m is not finite", o.name,
			                       (double)d->center[0], (double)d->center[1], (double)d->center[2]);
		if ((r = hsph__param_check_world(w, o.name, HSPH_PARAM_OUTLET_RADIUS, d->radius)) != HSPH_OK)
			return r;
	} else {
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: shape = %d is not a hsph_outlet_shape", o.name,
		                       (int)d->shape);
	}
	outlet *outlets = hsph__array_grow(set->outlets, &set->outlet_capacity, (size_t)set->outlet_count + 1, sizeof *set->outlets, 64);
	if (outlets == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory", o.name);
	set->outlets = outlets;
	if (out_id)
		*out_id = WORLD_ID(hsph_outlet_id, w, set->outlet_count);
	set->outlets[set->outlet_count++] = o;
	return HSPH_OK;
}

static void outlet_step(hsph_world *w, source_set *set, outlet *o)
{
	particle_store *ps = &w->particles;
	const hsph_outlet_def *d = &o->def;
	memset(o->last_step, 0, sizeof o->last_step);
	const float r2 = d->radius * d->radius;
	for (size_t i = 0; i < ps->count; ++i) {
		if (set->remove[i])
			continue;
		float x = ps->x[i], y = ps->y[i], z = ps->z[i];
		int inside;
		if (d->shape == HSPH_OUTLET_BOX) {
			inside = x >= d->min[0] && x <= d->max[0] && y >= d->min[1] && y <= d->max[1] && z >= d->min[2] &&
			         z <= d->max[2];
		} else {
			float ex = x - d->center[0], ey = y - d->center[1], ez = z - d->center[2];
			inside = ex * ex + ey * ey + ez * ez <= r2;
		}
		if (!inside)
			continue;
		set->remove[i] = 1;
		unsigned phase = ps->phase[i];
		o->removed[phase]++;
		o->last_step[phase]++;
		w->ledger[phase].outlet++;
	}
}

// ---------------------------------------------------------------------------------------------------
// Suction tools

hsph_result hsph_world_add_suction(hsph_world *w, const hsph_suction_def *def, hsph_suction_id *out_id)
{
	GUARD_MUTABLE(w);
	GUARD_DEF(w, def, offsetof(hsph_suction_def, position), "suction", "hsph_suction_def_init");
	hsph_result r;
	source_set *set = get_set(w);
	if (set == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the sources");
	suction_tool t;
	memset(&t, 0, sizeof t);
	hsph_suction_def_init(&t.def, sizeof t.def);
	memcpy(&t.def, def, def->struct_size < sizeof t.def ? def->struct_size : sizeof t.def);
	t.def.struct_size = sizeof t.def;
	copy_name(t.name, def->name, "suction", set->tool_count + 1);
	t.def.name = NULL;
	const hsph_suction_def *d = &t.def;
	const char *n = t.name;
	if (!finite3(d->position))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: position = (%g, %g, %g) m is not finite", n,
		                       (double)d->position[0], (double)d->position[1], (double)d->position[2]);
	if (!finite3(d->velocity))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: velocity = (%g, %g, %g) m/s is not finite", n,
		                       (double)d->velocity[0], (double)d->velocity[1], (double)d->velocity[2]);
	if ((r = hsph__param_check_world(w, n, HSPH_PARAM_SUCTION_RADIUS, d->radius)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, n, HSPH_PARAM_SUCTION_INFLUENCE_RADIUS, d->influence_radius)) != HSPH_OK)
		return r;
	if (d->influence_radius == 0.0f)
		t.def.influence_radius = 2.0f * d->radius;
	else if (!(d->influence_radius > d->radius))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT,
		                       "%s: influence_radius = %g m must be above radius = %g m (or 0 for 2 x radius)", n,
		                       (double)d->influence_radius, (double)d->radius);
	if ((r = hsph__param_check_world(w, n, HSPH_PARAM_SUCTION_MAX_RATE, d->max_rate)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, n, HSPH_PARAM_SUCTION_DRAW_SPEED, d->draw_speed)) != HSPH_OK ||
	    (r = hsph__param_check_world(w, n, HSPH_PARAM_SUCTION_RELAXATION_TIME, d->relaxation_time)) != HSPH_OK)
		return r;
	if (!finite3(d->motion_amplitude))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: motion_amplitude = (%g, %g, %g) m is not finite", n,
		                       (double)d->motion_amplitude[0], (double)d->motion_amplitude[1],
		                       (double)d->motion_amplitude[2]);
	if ((r = hsph__param_check_world(w, n, HSPH_PARAM_SUCTION_MOTION_FREQUENCY, d->motion_frequency)) != HSPH_OK)
		return r;
	memcpy(t.position, d->position, sizeof t.position);
	memcpy(t.velocity, d->velocity, sizeof t.velocity);
	t.active = d->active != 0;
	suction_tool *tools = hsph__array_grow(set->tools, &set->tool_capacity, (size_t)set->tool_count + 1, sizeof *set->tools, 64);
	if (tools == NULL)
		return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory", n);
	set->tools = tools;
	if (out_id)
		*out_id = WORLD_ID(hsph_suction_id, w, set->tool_count);
	set->tools[set->tool_count++] = t;
	return HSPH_OK;
}

static suction_tool *find_tool(hsph_world *w, hsph_suction_id id, const char *who)
{
	long k = WORLD_FIND_ID(w, id, w->sources ? w->sources->tool_count : 0u, who, "suction tool");
	return k < 0 ? NULL : &w->sources->tools[k];
}

hsph_result hsph_suction_set_pose(hsph_world *w, hsph_suction_id id, const float position[3], const float velocity[3])
{
	GUARD_OUTSIDE_STEP(w);
	suction_tool *t = find_tool(w, id, "hsph_suction_set_pose");
	if (t == NULL)
		return HSPH_ERROR_NOT_FOUND;
	if (position == NULL || !finite3(position))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: hsph_suction_set_pose: position is NULL or not finite",
		                       t->name);
	if (velocity && !finite3(velocity))
		return hsph__world_fail(w, HSPH_ERROR_INVALID_ARGUMENT, "%s: hsph_suction_set_pose: velocity is not finite", t->name);
	memcpy(t->position, position, sizeof t->position);
	for (int a = 0; a < 3; ++a)
		t->velocity[a] = velocity ? velocity[a] : 0.0f;
	t->host_pose = 1;
	return HSPH_OK;
}

hsph_result hsph_suction_set_active(hsph_world *w, hsph_suction_id id, int active)
{
	GUARD_OUTSIDE_STEP(w);
	suction_tool *t = find_tool(w, id, "hsph_suction_set_active");
	if (t == NULL)
		return HSPH_ERROR_NOT_FOUND;
	t->active = active != 0;
	return HSPH_OK;
}

static int compare_candidates(const void *a, const void *b)
{
	const suction_candidate *x = a, *y = b;
	if (x->d2 != y->d2)
		return x->d2 < y->d2 ? -1 : 1;
	return (x->id > y->id) - (x->id < y->id);
}

// Remove (nearest first, within the budget) and draw, for the step ending at t1. 0, or -1 when the
// candidate buffer could not grow (this tool has then changed nothing).
static int suction_step(hsph_world *w, source_set *set, suction_tool *t, double t1, double dt)
{
	particle_store *ps = &w->particles;
	const hsph_suction_def *d = &t->def;
	memset(t->last_step, 0, sizeof t->last_step);
	t->force[0] = t->force[1] = t->force[2] = 0.0;
	t->drawn = 0;
	if (!t->host_pose && d->motion_frequency > 0.0f) {
		double omega = 2.0 * PI * d->motion_frequency, s = sin(omega * t1), c = cos(omega * t1);
		for (int a = 0; a < 3; ++a) {
			t->position[a] = (float)(d->position[a] + d->motion_amplitude[a] * s);
			t->velocity[a] = (float)(d->motion_amplitude[a] * omega * c);
		}
	}
	if (!t->active)
		return 0;
	const float *c = t->position, *vt = t->velocity;
	const float R = d->radius, Ri = d->influence_radius, R2 = R * R, Ri2 = Ri * Ri;
	const double v0 = particle_volume(w);

	// Removal: the particles inside R, nearest first, ties by id.
	size_t n = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		if (set->remove[i])
			continue;
		float ex = ps->x[i] - c[0], ey = ps->y[i] - c[1], ez = ps->z[i] - c[2];
		float d2 = ex * ex + ey * ey + ez * ez;
		if (d2 > R2)
			continue;
		suction_candidate *grown = hsph__array_grow(set->candidates, &set->candidate_capacity, n + 1, sizeof *set->candidates, 64);
		if (grown == NULL)
			return -1;
		set->candidates = grown;
		set->candidates[n].d2 = d2;
		set->candidates[n].id = ps->id[i];
		set->candidates[n].index = (uint32_t)i;
		++n;
	}
	double budget = t->carry + (double)d->max_rate * dt;
	size_t taken = 0;
	if (n > 0 && budget >= v0) {
		qsort(set->candidates, n, sizeof *set->candidates, compare_candidates);
		for (; taken < n && budget >= v0; ++taken) {
			uint32_t i = set->candidates[taken].index;
			set->remove[i] = 1;
			unsigned phase = ps->phase[i];
			t->removed[phase]++;
			t->last_step[phase]++;
			w->ledger[phase].suction++;
			budget -= v0;
		}
	}
	t->carry = budget < v0 ? budget : v0;

	// Drawing: raise the inward speed toward u(r) (sources.h), over the relaxation time.
	if (d->draw_speed > 0.0f) {
		const float alpha = (float)(dt < d->relaxation_time ? dt / d->relaxation_time : 1.0);
		const float U = d->draw_speed, fade = 1.0f / (Ri - R);
		double force[3] = { 0.0, 0.0, 0.0 };
		for (size_t i = 0; i < ps->count; ++i) {
			if (set->remove[i])
				continue;
			float ex = c[0] - ps->x[i], ey = c[1] - ps->y[i], ez = c[2] - ps->z[i];
			float d2 = ex * ex + ey * ey + ez * ez;
			if (d2 >= Ri2)
				continue;
			t->drawn++;
			float r = sqrtf(d2);
			if (!(r > 1e-6f * R))
				continue; // at the centre there is no inward direction
			float nx = ex / r, ny = ey / r, nz = ez / r;
			float target = r <= R ? U : U * (R2 / d2) * (Ri - r) * fade;
			float inward = (ps->vx[i] - vt[0]) * nx + (ps->vy[i] - vt[1]) * ny + (ps->vz[i] - vt[2]) * nz;
			if (inward >= target)
				continue;
			float kick = alpha * (target - inward);
			float kx = kick * nx, ky = kick * ny, kz = kick * nz;
			ps->vx[i] += kx;
			ps->vy[i] += ky;
			ps->vz[i] += kz;
			ps->vhx[i] += kx;
			ps->vhy[i] += ky;
			ps->vhz[i] += kz;
			double m = w->sph.phase_mass[ps->phase[i]];
			force[0] -= m * kx;
			force[1] -= m * ky;
			force[2] -= m * kz;
		}
		for (int a = 0; a < 3; ++a)
			t->force[a] = force[a] / dt;
	}
	return 0;
}

// ---------------------------------------------------------------------------------------------------
// The step

hsph_result hsph__sources_step(hsph_world *w, double dt)
{
	source_set *set = w->sources;
	if (set == NULL)
		return HSPH_OK;
	particle_store *ps = &w->particles;
	const double t0 = w->time, t1 = w->time + dt;

	if (set->outlet_count > 0 || set->tool_count > 0) {
		uint8_t *remove = hsph__array_grow(set->remove, &set->remove_capacity, ps->count ? ps->count : 1, 1, 64);
		if (remove == NULL)
			return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "out of memory for the sinks (%zu particles)", ps->count);
		set->remove = remove;
		memset(set->remove, 0, ps->count);
		for (uint32_t k = 0; k < set->outlet_count; ++k)
			outlet_step(w, set, &set->outlets[k]);
		for (uint32_t k = 0; k < set->tool_count; ++k)
			if (suction_step(w, set, &set->tools[k], t1, dt) != 0)
				return hsph__world_fail(w, HSPH_ERROR_OUT_OF_MEMORY, "%s: out of memory", set->tools[k].name);
		size_t removed = 0;
		for (size_t i = 0; i < ps->count; ++i)
			removed += set->remove[i];
		if (removed > 0)
			hsph__neighbours_compact(w, set->remove);
	}
	for (uint32_t k = 0; k < set->emitter_count; ++k)
		emitter_step(w, set, &set->emitters[k], t0, dt);
	return HSPH_OK;
}

void hsph__sources_destroy(hsph_world *w)
{
	source_set *set = w->sources;
	if (set == NULL)
		return;
	for (uint32_t k = 0; k < set->emitter_count; ++k)
		hsph__mem_free(set->emitters[k].sites);
	hsph__mem_free(set->emitters);
	hsph__mem_free(set->outlets);
	hsph__mem_free(set->tools);
	hsph__mem_free(set->remove);
	hsph__mem_free(set->candidates);
	hsph__mem_free(set->nearby);
	hsph__mem_free(set);
	w->sources = NULL;
}

// ---------------------------------------------------------------------------------------------------
// Getters

hsph_emitter_id hsph_world_emitter_at(const hsph_world *w, size_t index)
{
	GUARD_WORLD_OR(w, ((hsph_emitter_id){ 0, 0 }));
	return WORLD_ID_AT(hsph_emitter_id, w, index, w->sources ? w->sources->emitter_count : 0u);
}

hsph_outlet_id hsph_world_outlet_at(const hsph_world *w, size_t index)
{
	GUARD_WORLD_OR(w, ((hsph_outlet_id){ 0, 0 }));
	return WORLD_ID_AT(hsph_outlet_id, w, index, w->sources ? w->sources->outlet_count : 0u);
}

hsph_suction_id hsph_world_suction_at(const hsph_world *w, size_t index)
{
	GUARD_WORLD_OR(w, ((hsph_suction_id){ 0, 0 }));
	return WORLD_ID_AT(hsph_suction_id, w, index, w->sources ? w->sources->tool_count : 0u);
}

hsph_result hsph_emitter_set_rate(hsph_world *w, hsph_emitter_id id, double rate)
{
	GUARD_OUTSIDE_STEP(w);
	long k = WORLD_FIND_ID(w, id, w->sources ? w->sources->emitter_count : 0u, __func__, "emitter");
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	emitter *e = &w->sources->emitters[k];
	hsph_result r = hsph__param_check_world(w, e->name, HSPH_PARAM_EMITTER_RATE, rate);
	if (r != HSPH_OK)
		return r;
	// Each step emits the integral of the rate over the step with the parameters of that step, so a
	// new rate simply applies from the next step on (the pulsatile shape is kept, scaled to the new mean).
	e->def.rate = (float)rate;
	const hsph_emitter_def *d = &e->def;
	e->diastolic_rate = d->rate / (1.0 + (d->systolic_ratio - 1.0) * 2.0 * d->systolic_fraction / PI);
	return HSPH_OK;
}

hsph_result hsph_emitter_get_stats(const hsph_world *w, hsph_emitter_id id, hsph_emitter_stats *stats,
                                   size_t stats_size)
{
	GUARD_WORLD(w);
	if (stats == NULL)
		return HSPH_ERROR_INVALID_ARGUMENT;
	long k = WORLD_ID_SLOT(w, id, w->sources ? w->sources->emitter_count : 0u);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	const emitter *e = &w->sources->emitters[k];
	hsph_emitter_stats s;
	memset(&s, 0, sizeof s);
	s.emitted_particles = e->emitted;
	s.emitted_volume = (double)e->emitted * particle_volume(w);
	s.target_volume = e->target;
	s.owed_volume = e->owed;
	s.dropped_volume = e->dropped;
	s.blocked_sites = e->blocked;
	s.last_step_particles = e->last_step;
	s.rate = e->rate_now;
	s.speed = e->speed_now;
	s.layer_sites = e->site_count;
	s.layer_volume = e->layer_volume;
	memcpy(stats, &s, stats_size < sizeof s ? stats_size : sizeof s);
	return HSPH_OK;
}

// Removal counters of one phase, or their sum.
static uint64_t phase_count(const uint64_t counts[HSPH_MAX_PHASES], uint32_t phase)
{
	if (phase != HSPH_ALL_PHASES)
		return counts[phase];
	uint64_t sum = 0;
	for (int k = 0; k < HSPH_MAX_PHASES; ++k)
		sum += counts[k];
	return sum;
}

static int phase_ok(const hsph_world *w, uint32_t phase)
{
	return phase == HSPH_ALL_PHASES || phase < w->sph.phase_count;
}

hsph_result hsph_outlet_get_stats(const hsph_world *w, hsph_outlet_id id, uint32_t phase, hsph_sink_stats *stats,
                                  size_t stats_size)
{
	GUARD_WORLD(w);
	if (stats == NULL || !phase_ok(w, phase))
		return HSPH_ERROR_INVALID_ARGUMENT;
	long k = WORLD_ID_SLOT(w, id, w->sources ? w->sources->outlet_count : 0u);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	const outlet *o = &w->sources->outlets[k];
	hsph_sink_stats s;
	memset(&s, 0, sizeof s);
	s.removed_particles = phase_count(o->removed, phase);
	s.removed_volume = (double)s.removed_particles * particle_volume(w);
	s.last_step_particles = phase_count(o->last_step, phase);
	s.last_step_volume = (double)s.last_step_particles * particle_volume(w);
	memcpy(stats, &s, stats_size < sizeof s ? stats_size : sizeof s);
	return HSPH_OK;
}

hsph_result hsph_suction_get_stats(const hsph_world *w, hsph_suction_id id, uint32_t phase, hsph_sink_stats *stats,
                                   size_t stats_size)
{
	GUARD_WORLD(w);
	if (stats == NULL || !phase_ok(w, phase))
		return HSPH_ERROR_INVALID_ARGUMENT;
	long k = WORLD_ID_SLOT(w, id, w->sources ? w->sources->tool_count : 0u);
	if (k < 0)
		return HSPH_ERROR_NOT_FOUND;
	const suction_tool *t = &w->sources->tools[k];
	hsph_sink_stats s;
	memset(&s, 0, sizeof s);
	s.removed_particles = phase_count(t->removed, phase);
	s.removed_volume = (double)s.removed_particles * particle_volume(w);
	s.last_step_particles = phase_count(t->last_step, phase);
	s.last_step_volume = (double)s.last_step_particles * particle_volume(w);
	for (int a = 0; a < 3; ++a) {
		s.force[a] = t->force[a];
		s.position[a] = t->position[a];
		s.velocity[a] = t->velocity[a];
	}
	s.drawn_particles = t->drawn;
	s.carry_volume = t->carry;
	memcpy(stats, &s, stats_size < sizeof s ? stats_size : sizeof s);
	return HSPH_OK;
}

hsph_result hsph_world_get_volume_stats(const hsph_world *w, uint32_t phase, hsph_volume_stats *stats, size_t stats_size)
{
	GUARD_WORLD(w);
	if (stats == NULL || !phase_ok(w, phase))
		return HSPH_ERROR_INVALID_ARGUMENT;
	hsph_volume_stats s;
	memset(&s, 0, sizeof s);
	for (uint32_t k = 0; k < w->sph.phase_count; ++k) {
		if (phase != HSPH_ALL_PHASES && k != phase)
			continue;
		const phase_ledger *l = &w->ledger[k];
		s.initial_particles += l->initial;
		s.emitted_particles += l->emitted;
		s.outlet_particles += l->outlet;
		s.suction_particles += l->suction;
		s.host_removed_particles += l->host_removed;
		s.unstable_particles += l->unstable;
	}
	const particle_store *ps = &w->particles;
	for (size_t i = 0; i < ps->count; ++i)
		s.present_particles += phase == HSPH_ALL_PHASES || ps->phase[i] == phase;
	const double v0 = particle_volume(w);
	s.particle_volume = v0;
	s.initial_volume = (double)s.initial_particles * v0;
	s.emitted_volume = (double)s.emitted_particles * v0;
	s.outlet_volume = (double)s.outlet_particles * v0;
	s.suction_volume = (double)s.suction_particles * v0;
	s.host_removed_volume = (double)s.host_removed_particles * v0;
	s.present_volume = (double)s.present_particles * v0;
	s.unstable_volume = (double)s.unstable_particles * v0;
	memcpy(stats, &s, stats_size < sizeof s ? stats_size : sizeof s);
	return HSPH_OK;
}
