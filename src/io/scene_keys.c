// Scene files: the sections and their keys. Everything about a key lives in one table row (where it
// is stored, how it is read, where its range comes from), everything about a section in another: a new
// section or key is a few lines here. The begin functions add the section's object, the finish ones
// make the checks between keys, which may come in any order.
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "base/alloc.h"
#include "io/scene_internal.h"

// ---------------------------------------------------------------------------------------------------
// Checks between keys of one section, made when the section ends

// "(line 12)" or "(default)"
static const char *where(int line, char *buf, size_t size)
{
	if (line > 0)
		snprintf(buf, size, "(line %d)", line);
	else
		snprintf(buf, size, "(default)");
	return buf;
}

// max > min (strict) or max >= min on each axis; names the section's header line.
static int check_corners(parser *p, const float min[3], int min_line, const float max[3], int max_line, int strict)
{
	static const char axis[3] = { 'x', 'y', 'z' };
	for (int a = 0; a < 3; ++a) {
		if (strict ? max[a] > min[a] : max[a] >= min[a])
			continue;
		char wmin[32], wmax[32];
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->section_line,
		                 "[%s]: %c: max %g m %s must be %s min %g m %s", p->section_label, axis[a], max[a],
		                 where(max_line, wmax, sizeof wmax), strict ? "above" : "at least", min[a],
		                 where(min_line, wmin, sizeof wmin));
	}
	return 1;
}

enum { MODEL_DEFAULT = 0, MODEL_PAPER = 1 };

enum {
	FLUID_REST_DENSITY,
	FLUID_STIFFNESS,
	FLUID_VISCOSITY,
	FLUID_SPACING,
	FLUID_SUPPORT,
	FLUID_CLAMP_NEGATIVE_PRESSURE,
	FLUID_DENSITY_KERNEL,
	FLUID_PRESSURE_FORM,
	FLUID_GRADIENT_CORRECTION,
	FLUID_MODEL,
	FLUID_SURFACE_TENSION,
	FLUID_SURFACE_TENSION_MODEL,
	FLUID_SURFACE_THRESHOLD,
	FLUID_VISCOSITY_CORRECTION,
	FLUID_KEY_COUNT
};

static int finish_fluid(parser *p)
{
	hsph_world_def *d = &p->scene->def;
	if (p->key_line[FLUID_MODEL]) {
		// A shorthand for four keys; keys written out in the file win, wherever they stand.
		hsph_world_def m;
		hsph_world_def_init(&m, sizeof m);
		if (p->model == MODEL_PAPER) {
			m.density_kernel = HSPH_DENSITY_POLY6;
			m.pressure_form = HSPH_PRESSURE_PAPER;
			m.gradient_correction = 0;
			m.viscosity_correction = 0;
			m.surface_tension_model = HSPH_TENSION_PAPER;
		}
		if (!p->key_line[FLUID_DENSITY_KERNEL])
			d->density_kernel = m.density_kernel;
		if (!p->key_line[FLUID_PRESSURE_FORM])
			d->pressure_form = m.pressure_form;
		if (!p->key_line[FLUID_GRADIENT_CORRECTION])
			d->gradient_correction = m.gradient_correction;
		if (!p->key_line[FLUID_VISCOSITY_CORRECTION])
			d->viscosity_correction = m.viscosity_correction;
		if (!p->key_line[FLUID_SURFACE_TENSION_MODEL])
			d->surface_tension_model = m.surface_tension_model;
	}
	if (p->key_line[FLUID_SUPPORT]) {
		hsph_param_info info;
		if (hsph_param_get_info(HSPH_PARAM_SUPPORT_RATIO, &info) != HSPH_OK)
			return 1;
		value_range r = { info.min, info.max, info.unit, 0, 0 };
		double support = p->key_value[FLUID_SUPPORT];
		double spacing = p->key_line[FLUID_SPACING] ? p->key_value[FLUID_SPACING] : (double)d->spacing;
		if (!hsph__scene_in_range(support / spacing, &r)) {
			char range[128], wsp[32];
			return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->key_line[FLUID_SUPPORT],
			                 "[%s] support = %g: support / spacing = %g with spacing = %g m %s is out of range (%s)",
			                 p->section_label, support, support / spacing, spacing,
			                 where(p->key_line[FLUID_SPACING], wsp, sizeof wsp), hsph__scene_describe_range(&r, range, sizeof range));
		}
		// The library checks (double)support / spacing of the floats, and a ratio written exactly on a
		// bound (0.0015 / 0.001) can fall just outside it there: step support inwards by an ulp or two.
		float h = d->support;
		for (int i = 0; i < 4 && !hsph__scene_in_range((double)h / d->spacing, &r); ++i)
			h = nextafterf(h, (double)h / d->spacing < r.min ? INFINITY : -INFINITY);
		d->support = h;
	}
	return 1;
}

enum { DOMAIN_MIN, DOMAIN_MAX, DOMAIN_PERIODIC };

static int finish_domain(parser *p)
{
	const hsph_world_def *d = &p->scene->def;
	return check_corners(p, d->domain_min, p->key_line[DOMAIN_MIN], d->domain_max, p->key_line[DOMAIN_MAX], 1);
}

enum { BLOCK_MIN, BLOCK_MAX, BLOCK_VELOCITY, BLOCK_PHASE };

static int begin_block(parser *p, const char *name)
{
	hsph_scene *s = p->scene;
	{
		scene_block *grown = hsph__array_grow(s->blocks, &s->block_capacity, s->block_count + 1, sizeof *grown, 4);
		if (grown == NULL)
			return hsph__scene_fail_memory(p);
		s->blocks = grown;
	}
	scene_block *b = &s->blocks[s->block_count];
	b->name = hsph__scene_copy_string_n(name, strlen(name));
	if (b->name == NULL)
		return hsph__scene_fail_memory(p);
	hsph_block_def_init(&b->def, sizeof b->def);
	b->line = p->line;
	b->phase.name = NULL;
	b->phase.line = 0;
	s->block_count++;
	return 1;
}

static int finish_block(parser *p)
{
	const hsph_block_def *b = &p->scene->blocks[p->scene->block_count - 1].def;
	return check_corners(p, b->min, p->key_line[BLOCK_MIN], b->max, p->key_line[BLOCK_MAX], 0);
}

enum { PHASE_REST_DENSITY, PHASE_VISCOSITY };

static int begin_phase(parser *p, const char *name)
{
	hsph_scene *s = p->scene;
	if (strcmp(name, "fluid") == 0)
		return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, p->line,
		                 "[phase fluid]: `fluid` names the world's own liquid (the [fluid] section); choose another name");
	if (s->phase_count + 1 >= HSPH_MAX_PHASES)
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->line,
		                 "[phase %s]: a world holds at most %d phases, the [fluid] included", name, HSPH_MAX_PHASES);
	scene_phase *items = hsph__scene_grow_items(p, s->phases, s->phase_count, &s->phase_capacity, sizeof *items);
	if (items == NULL)
		return 0;
	s->phases = items;
	scene_phase *ph = &items[s->phase_count];
	if ((ph->name = hsph__scene_copy_string_n(name, strlen(name))) == NULL)
		return hsph__scene_fail_memory(p);
	hsph_phase_def_init(&ph->def, sizeof ph->def);
	ph->line = p->line;
	s->phase_count++;
	return 1;
}

enum {
	EMITTER_CENTER,
	EMITTER_DIRECTION,
	EMITTER_RADIUS,
	EMITTER_RATE,
	EMITTER_WAVEFORM,
	EMITTER_HEART_RATE,
	EMITTER_SYSTOLIC_RATIO,
	EMITTER_SYSTOLIC_FRACTION,
	EMITTER_SPEED,
	EMITTER_START_TIME,
	EMITTER_STOP_TIME,
	EMITTER_PHASE,
	EMITTER_KEY_COUNT
};

static int begin_emitter(parser *p, const char *name)
{
	hsph_scene *s = p->scene;
	scene_emitter *items = hsph__scene_grow_items(p, s->emitters, s->emitter_count, &s->emitter_capacity, sizeof *items);
	if (items == NULL)
		return 0;
	s->emitters = items;
	scene_emitter *e = &items[s->emitter_count];
	if ((e->name = hsph__scene_copy_string_n(name, strlen(name))) == NULL)
		return hsph__scene_fail_memory(p);
	hsph_emitter_def_init(&e->def, sizeof e->def);
	e->line = p->line;
	s->emitter_count++;
	return 1;
}

static int finish_emitter(parser *p)
{
	const scene_emitter *e = &p->scene->emitters[p->scene->emitter_count - 1];
	const int *kl = p->key_line;
	if (!kl[EMITTER_RADIUS])
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->section_line, "[%s]: missing `radius` (m, of the disc)",
		                 p->section_label);
	const float *d = e->def.direction;
	if (d[0] == 0.0f && d[1] == 0.0f && d[2] == 0.0f)
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, kl[EMITTER_DIRECTION], "[%s] direction = 0 0 0: not a direction",
		                 p->section_label);
	if (!(e->def.stop_time > e->def.start_time)) {
		char wstart[32];
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, kl[EMITTER_STOP_TIME],
		                 "[%s] stop_time = %g: must be after start_time = %g s %s", p->section_label, e->def.stop_time,
		                 e->def.start_time, where(kl[EMITTER_START_TIME], wstart, sizeof wstart));
	}
	return 1;
}

enum { OUTLET_SHAPE, OUTLET_MIN, OUTLET_MAX, OUTLET_CENTER, OUTLET_RADIUS, OUTLET_KEY_COUNT };

static int begin_outlet(parser *p, const char *name)
{
	hsph_scene *s = p->scene;
	scene_outlet *items = hsph__scene_grow_items(p, s->outlets, s->outlet_count, &s->outlet_capacity, sizeof *items);
	if (items == NULL)
		return 0;
	s->outlets = items;
	scene_outlet *o = &items[s->outlet_count];
	if ((o->name = hsph__scene_copy_string_n(name, strlen(name))) == NULL)
		return hsph__scene_fail_memory(p);
	hsph_outlet_def_init(&o->def, sizeof o->def);
	o->line = p->line;
	s->outlet_count++;
	return 1;
}

static int finish_outlet(parser *p)
{
	const scene_outlet *o = &p->scene->outlets[p->scene->outlet_count - 1];
	const int *kl = p->key_line;
	// Each shape's keys; all of them are needed (an outlet has no default place).
	static const struct { int key; const char *name; int32_t shape; } owner[] = {
		{ OUTLET_MIN, "min", HSPH_OUTLET_BOX },
		{ OUTLET_MAX, "max", HSPH_OUTLET_BOX },
		{ OUTLET_CENTER, "center", HSPH_OUTLET_SPHERE },
		{ OUTLET_RADIUS, "radius", HSPH_OUTLET_SPHERE },
	};
	const char *shape_name[2] = { "box", "sphere" };
	for (size_t i = 0; i < COUNT(owner); ++i) {
		if (kl[owner[i].key] && o->def.shape != owner[i].shape)
			return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, kl[owner[i].key], "[%s] %s: a key of shape = %s, but the outlet is a %s",
			                 p->section_label, owner[i].name, shape_name[owner[i].shape], shape_name[o->def.shape]);
		if (!kl[owner[i].key] && o->def.shape == owner[i].shape)
			return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->section_line, "[%s]: shape = %s needs `%s`", p->section_label,
			                 shape_name[owner[i].shape], owner[i].name);
	}
	if (o->def.shape == HSPH_OUTLET_BOX)
		return check_corners(p, o->def.min, kl[OUTLET_MIN], o->def.max, kl[OUTLET_MAX], 0);
	return 1;
}

enum {
	SUCTION_POSITION,
	SUCTION_VELOCITY,
	SUCTION_RADIUS,
	SUCTION_INFLUENCE_RADIUS,
	SUCTION_MAX_RATE,
	SUCTION_DRAW_SPEED,
	SUCTION_RELAXATION_TIME,
	SUCTION_MOTION_AMPLITUDE,
	SUCTION_MOTION_FREQUENCY,
	SUCTION_ACTIVE,
	SUCTION_KEY_COUNT
};

static int begin_suction(parser *p, const char *name)
{
	hsph_scene *s = p->scene;
	scene_suction *items = hsph__scene_grow_items(p, s->suctions, s->suction_count, &s->suction_capacity, sizeof *items);
	if (items == NULL)
		return 0;
	s->suctions = items;
	scene_suction *t = &items[s->suction_count];
	if ((t->name = hsph__scene_copy_string_n(name, strlen(name))) == NULL)
		return hsph__scene_fail_memory(p);
	hsph_suction_def_init(&t->def, sizeof t->def);
	t->line = p->line;
	s->suction_count++;
	return 1;
}

static int finish_suction(parser *p)
{
	const scene_suction *t = &p->scene->suctions[p->scene->suction_count - 1];
	const int *kl = p->key_line;
	if (!kl[SUCTION_RADIUS])
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->section_line, "[%s]: missing `radius` (m, of the tip)",
		                 p->section_label);
	if (kl[SUCTION_INFLUENCE_RADIUS] && t->def.influence_radius != 0.0f && !(t->def.influence_radius > t->def.radius))
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, kl[SUCTION_INFLUENCE_RADIUS],
		                 "[%s] influence_radius = %g: must be above radius = %g m (line %d)", p->section_label,
		                 (double)t->def.influence_radius, (double)t->def.radius, kl[SUCTION_RADIUS]);
	return 1;
}

// Every `phase = NAME` into its index, once the whole file (and so every [phase NAME]) is read.
static int resolve_phase(parser *p, const phase_ref *ref, const char *kind, const char *owner, uint32_t *out)
{
	const hsph_scene *s = p->scene;
	if (ref->name == NULL)
		return 1;
	if (strcmp(ref->name, "fluid") == 0) {
		*out = 0;
		return 1;
	}
	for (size_t k = 0; k < s->phase_count; ++k)
		if (strcmp(s->phases[k].name, ref->name) == 0) {
			*out = (uint32_t)k + 1;
			return 1;
		}
	return hsph__scene_fail_line(p, HSPH_ERROR_PARSE, ref->line,
	                 "[%s %s] phase = %s: no [phase %s] section in the file (phase = fluid is the [fluid])", kind, owner,
	                 ref->name, ref->name);
}

int hsph__scene_resolve_phases(parser *p)
{
	hsph_scene *s = p->scene;
	for (size_t i = 0; i < s->block_count; ++i)
		if (!resolve_phase(p, &s->blocks[i].phase, "block", s->blocks[i].name, &s->blocks[i].def.phase))
			return 0;
	for (size_t i = 0; i < s->emitter_count; ++i)
		if (!resolve_phase(p, &s->emitters[i].phase, "emitter", s->emitters[i].name, &s->emitters[i].def.phase))
			return 0;
	return 1;
}

enum {
	RENDER_WIDTH,
	RENDER_HEIGHT,
	RENDER_EYE,
	RENDER_TARGET,
	RENDER_UP,
	RENDER_FOV,
	RENDER_BACKGROUND,
	RENDER_LIGHT,
	RENDER_AMBIENT,
	RENDER_COLOR_BY,
	RENDER_SPEED_MAX,
	RENDER_PARTICLE_RADIUS,
	RENDER_MESH_OPACITY,
	RENDER_PARTICLES,
	RENDER_SURFACE,
	RENDER_MESHES,
	RENDER_BOX,
	RENDER_TEXT,
	RENDER_KEY_COUNT
};

// A camera placed by hand replaces the automatic framing; the target defaults to the domain centre.
static int finish_render(parser *p)
{
	hsph_render_settings *r = &p->scene->render;
	if (p->key_line[RENDER_EYE] || p->key_line[RENDER_TARGET])
		r->camera_auto = 0;
	p->scene->render_target_set = p->key_line[RENDER_TARGET] != 0;
	if (p->key_line[RENDER_UP] && r->up[0] == 0.0f && r->up[1] == 0.0f && r->up[2] == 0.0f)
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->key_line[RENDER_UP], "[render] up = 0 0 0: not a direction");
	return 1;
}

enum {
	MESH_FILE,
	MESH_GENERATOR,
	MESH_MIN,
	MESH_MAX,
	MESH_CELLS,
	MESH_ORIGIN,
	MESH_INNER_RADIUS,
	MESH_WALL_THICKNESS,
	MESH_LENGTH,
	MESH_SEGMENTS_AROUND,
	MESH_SEGMENTS_ALONG,
	MESH_LAYERS,
	MESH_YOUNG,
	MESH_POISSON,
	MESH_DENSITY,
	MESH_DAMPING_MASS,
	MESH_DAMPING_STIFFNESS,
	MESH_ROTATION,
	MESH_CG_TOLERANCE,
	MESH_CG_MAX_ITERATIONS,
	MESH_PLASTIC_YIELD,
	MESH_PLASTIC_CREEP,
	MESH_PLASTIC_MAX,
	MESH_STEP_INTERVAL,
	MESH_RIGID,
	MESH_FIXED,
	MESH_WOUND,
	MESH_COUPLING,
	MESH_ADHESION,
	MESH_REPULSION,
	MESH_FRICTION,
	MESH_PSEUDO_SPACING,
	MESH_KEY_COUNT
};

static int begin_mesh(parser *p, const char *name)
{
	hsph_scene *s = p->scene;
	{
		scene_mesh *grown = hsph__array_grow(s->meshes, &s->mesh_capacity, s->mesh_count + 1, sizeof *grown, 4);
		if (grown == NULL)
			return hsph__scene_fail_memory(p);
		s->meshes = grown;
	}
	scene_mesh *m = &s->meshes[s->mesh_count];
	memset(m, 0, sizeof *m);
	m->name = hsph__scene_copy_string_n(name, strlen(name));
	if (m->name == NULL)
		return hsph__scene_fail_memory(p);
	hsph_mesh_def_init(&m->def, sizeof m->def);
	hsph_coupling_def_init(&m->coupling, sizeof m->coupling);
	m->line = p->line;
	// The vessel of docs/fem.md: 12 x 8 x 1 cells = 576 tetrahedra, the size of the paper's 560.
	m->tube.segments_around = 12;
	m->tube.segments_along = 8;
	m->tube.layers = 1;
	s->mesh_count++;
	return 1;
}

static int finish_mesh(parser *p)
{
	const scene_mesh *m = &p->scene->meshes[p->scene->mesh_count - 1];
	const int *kl = p->key_line;
	if (kl[MESH_FILE] && kl[MESH_GENERATOR])
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, kl[MESH_GENERATOR],
		                 "[%s]: generator and file (line %d) both given; a mesh comes from one of them",
		                 p->section_label, kl[MESH_FILE]);
	if (!kl[MESH_FILE] && !kl[MESH_GENERATOR])
		return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->section_line,
		                 "[%s]: missing `file = BASE` (a TetGen mesh) or `generator = box|tube`", p->section_label);
	// Each generator's keys, and which of them have no default.
	static const struct { int key; const char *name; int generator, required; } owner[] = {
		{ MESH_MIN, "min", GENERATOR_BOX, 1 },
		{ MESH_MAX, "max", GENERATOR_BOX, 1 },
		{ MESH_CELLS, "cells", GENERATOR_BOX, 1 },
		{ MESH_ORIGIN, "origin", GENERATOR_TUBE, 0 },
		{ MESH_INNER_RADIUS, "inner_radius", GENERATOR_TUBE, 1 },
		{ MESH_WALL_THICKNESS, "wall_thickness", GENERATOR_TUBE, 1 },
		{ MESH_LENGTH, "length", GENERATOR_TUBE, 1 },
		{ MESH_SEGMENTS_AROUND, "segments_around", GENERATOR_TUBE, 0 },
		{ MESH_SEGMENTS_ALONG, "segments_along", GENERATOR_TUBE, 0 },
		{ MESH_LAYERS, "layers", GENERATOR_TUBE, 0 },
	};
	// A rigid mesh holds every node already: a `fixed` box would say something that cannot happen.
	for (size_t k = 0; m->def.rigid && k < m->fixed_count; ++k)
		if (!m->fixed[k].wound)
			return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, m->fixed[k].line,
			                 "[%s] fixed: the mesh is rigid (line %d): every node is held already; remove the key",
			                 p->section_label, kl[MESH_RIGID]);
	const char *generator_name[3] = { "none", "box", "tube" };
	for (size_t i = 0; i < COUNT(owner); ++i) {
		const char *key = owner[i].name;
		if (kl[owner[i].key] && m->generator != owner[i].generator)
			return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, kl[owner[i].key],
			                 "[%s] %s: a key of generator = %s, but the mesh %s", p->section_label, key,
			                 generator_name[owner[i].generator],
			                 kl[MESH_FILE] ? "is read from a file" : m->generator == GENERATOR_BOX ? "is a box" : "is a tube");
		if (!kl[owner[i].key] && owner[i].required && m->generator == owner[i].generator)
			return hsph__scene_fail_line(p, HSPH_ERROR_INVALID_ARGUMENT, p->section_line, "[%s]: generator = %s needs `%s`",
			                 p->section_label, generator_name[owner[i].generator], key);
	}
	if (m->generator == GENERATOR_BOX)
		return check_corners(p, m->box.min, kl[MESH_MIN], m->box.max, kl[MESH_MAX], 1);
	return 1;
}

// ---------------------------------------------------------------------------------------------------
// The tables

static const enum_word bool_words[] = {
	{ "true", 1 }, { "false", 0 }, { "yes", 1 }, { "no", 0 }, { "on", 1 }, { "off", 0 }, { "1", 1 }, { "0", 0 },
	{ NULL, 0 },
};
static const enum_word density_kernel_words[] = {
	{ "spiky", HSPH_DENSITY_SPIKY }, { "poly6", HSPH_DENSITY_POLY6 }, { NULL, 0 },
};
static const enum_word pressure_form_words[] = {
	{ "symmetric", HSPH_PRESSURE_SYMMETRIC }, { "paper", HSPH_PRESSURE_PAPER }, { NULL, 0 },
};
static const enum_word tension_model_words[] = {
	{ "morris", HSPH_TENSION_MORRIS }, { "paper", HSPH_TENSION_PAPER }, { NULL, 0 },
};
static const enum_word instability_words[] = {
	{ "stop", HSPH_INSTABILITY_STOP }, { "recover", HSPH_INSTABILITY_RECOVER }, { NULL, 0 },
};
static const enum_word solver_words[] = {
	{ "wcsph", HSPH_SOLVER_WCSPH }, { "dfsph", HSPH_SOLVER_DFSPH }, { NULL, 0 },
};
static const enum_word color_by_words[] = {
	{ "speed", HSPH_RENDER_COLOR_SPEED }, { "phase", HSPH_RENDER_COLOR_PHASE }, { NULL, 0 },
};
static const enum_word model_words[] = {
	{ "default", MODEL_DEFAULT }, { "paper", MODEL_PAPER }, { NULL, 0 },
};
static const enum_word generator_words[] = {
	{ "box", GENERATOR_BOX }, { "tube", GENERATOR_TUBE }, { NULL, 0 },
};
static const enum_word rotation_words[] = {
	{ "element", HSPH_FEM_ROTATION_ELEMENT }, { "vertex", HSPH_FEM_ROTATION_VERTEX },
	{ "none", HSPH_FEM_ROTATION_NONE }, { NULL, 0 },
};
static const enum_word waveform_words[] = {
	{ "fixed", HSPH_WAVEFORM_FIXED }, { "pulsatile", HSPH_WAVEFORM_PULSATILE }, { NULL, 0 },
};
static const enum_word outlet_shape_words[] = {
	{ "box", HSPH_OUTLET_BOX }, { "sphere", HSPH_OUTLET_SPHERE }, { NULL, 0 },
};

// Where a key is stored, and where its range comes from.
#define DEF(field) TARGET_DEF, offsetof(hsph_world_def, field)
#define RUN(field) TARGET_RUN, offsetof(hsph_run_settings, field)
#define BLOCK(field) TARGET_BLOCK, offsetof(hsph_block_def, field)
#define PARSER(field) TARGET_PARSER, offsetof(parser, field)
#define MESH(field) TARGET_MESH, offsetof(scene_mesh, field)
#define RENDER(field) TARGET_RENDER, offsetof(hsph_render_settings, field)
#define SCENE_BLOCK(field) TARGET_SCENE_BLOCK, offsetof(scene_block, field)
#define PHASE(field) TARGET_PHASE, offsetof(scene_phase, field)
#define EMITTER(field) TARGET_EMITTER, offsetof(scene_emitter, field)
#define OUTLET(field) TARGET_OUTLET, offsetof(scene_outlet, field)
#define SUCTION(field) TARGET_SUCTION, offsetof(scene_suction, field)
#define PARAM(param) param, { 0.0, 0.0, NULL, 0, 0 }
#define RANGE(lo, hi, unit, lo_open, hi_open) NO_PARAM, { lo, hi, unit, lo_open, hi_open }
#define WORDS NO_PARAM, { 0.0, 0.0, NULL, 0, 0 }
// A position in m: the coordinate range of the domain.
#define POSITION PARAM(HSPH_PARAM_DOMAIN)

// Keys with a RANGE(...) have no hsph_param: their range is the scene's own (a limit of the syntax or of
// the field's type, or of a setting only the host reads), said beside each. Every other range is the
// library's, from hsph_param_get_info(), so that a scene that parses also builds (tests/test_scene.c
// walks these tables against the library's).
static const key_spec simulation_keys[] = {
	// hsph_run_settings are the host's (the CLI's run loop); the library never sees them.
	{ "end_time", hsph__scene_apply_double, RUN(end_time), RANGE(0.0, INFINITY, "s", 1, 1), NULL },
	{ "dt", hsph__scene_apply_dt, RUN(dt), RANGE(0.0, 1.0, "s", 1, 0), NULL },
	{ "cfl", hsph__scene_apply_float, DEF(cfl), PARAM(HSPH_PARAM_CFL), NULL },
	{ "max_dt", hsph__scene_apply_float, DEF(max_dt), PARAM(HSPH_PARAM_MAX_DT), NULL },
	{ "gravity", hsph__scene_apply_vec3, DEF(gravity), PARAM(HSPH_PARAM_GRAVITY), NULL },
	{ "threads", hsph__scene_apply_int, DEF(num_threads), PARAM(HSPH_PARAM_NUM_THREADS), NULL },
	{ "on_instability", hsph__scene_apply_enum, DEF(on_instability), WORDS, instability_words },
	// The range of the uint32_t field.
	{ "max_particles", hsph__scene_apply_uint, DEF(max_particles), RANGE(0.0, 4294967295.0, NULL, 0, 0), NULL },
	{ "max_memory_mib", hsph__scene_apply_uint, DEF(max_memory_mib), RANGE(0.0, 4294967295.0, "MiB", 0, 0), NULL },
	{ "solver", hsph__scene_apply_enum, DEF(solver), WORDS, solver_words },
	{ "density_tolerance", hsph__scene_apply_float, DEF(density_tolerance), PARAM(HSPH_PARAM_DENSITY_TOLERANCE), NULL },
	{ "divergence_tolerance", hsph__scene_apply_float, DEF(divergence_tolerance), PARAM(HSPH_PARAM_DIVERGENCE_TOLERANCE),
	  NULL },
	{ "max_solver_iterations", hsph__scene_apply_uint, DEF(max_solver_iterations), PARAM(HSPH_PARAM_MAX_SOLVER_ITERATIONS),
	  NULL },
	{ "step_budget_ms", hsph__scene_apply_float, DEF(step_budget_ms), PARAM(HSPH_PARAM_STEP_BUDGET), NULL },
};

static const key_spec fluid_keys[FLUID_KEY_COUNT] = {
	[FLUID_REST_DENSITY] = { "rest_density", hsph__scene_apply_float, DEF(rest_density), PARAM(HSPH_PARAM_REST_DENSITY), NULL },
	[FLUID_STIFFNESS] = { "stiffness", hsph__scene_apply_float, DEF(stiffness), PARAM(HSPH_PARAM_STIFFNESS), NULL },
	[FLUID_VISCOSITY] = { "viscosity", hsph__scene_apply_float, DEF(viscosity), PARAM(HSPH_PARAM_VISCOSITY), NULL },
	[FLUID_SPACING] = { "spacing", hsph__scene_apply_float, DEF(spacing), PARAM(HSPH_PARAM_SPACING), NULL },
	// Only kept a float here; its range is that of support / spacing, checked in finish_fluid().
	[FLUID_SUPPORT] = { "support", hsph__scene_apply_float, DEF(support), RANGE(-FLT_MAX, FLT_MAX, "m", 0, 0), NULL },
	[FLUID_CLAMP_NEGATIVE_PRESSURE] = { "clamp_negative_pressure", hsph__scene_apply_enum, DEF(clamp_negative_pressure), WORDS,
	                                    bool_words },
	[FLUID_DENSITY_KERNEL] = { "density_kernel", hsph__scene_apply_enum, DEF(density_kernel), WORDS, density_kernel_words },
	[FLUID_PRESSURE_FORM] = { "pressure_form", hsph__scene_apply_enum, DEF(pressure_form), WORDS, pressure_form_words },
	[FLUID_GRADIENT_CORRECTION] = { "gradient_correction", hsph__scene_apply_enum, DEF(gradient_correction), WORDS, bool_words },
	[FLUID_MODEL] = { "model", hsph__scene_apply_enum, PARSER(model), WORDS, model_words },
	[FLUID_SURFACE_TENSION] = { "surface_tension", hsph__scene_apply_float, DEF(surface_tension), PARAM(HSPH_PARAM_SURFACE_TENSION),
	                            NULL },
	[FLUID_SURFACE_TENSION_MODEL] = { "surface_tension_model", hsph__scene_apply_enum, DEF(surface_tension_model), WORDS,
	                                  tension_model_words },
	[FLUID_SURFACE_THRESHOLD] = { "surface_threshold", hsph__scene_apply_float, DEF(surface_threshold),
	                              PARAM(HSPH_PARAM_SURFACE_THRESHOLD), NULL },
	[FLUID_VISCOSITY_CORRECTION] = { "viscosity_correction", hsph__scene_apply_enum, DEF(viscosity_correction), WORDS,
	                                 bool_words },
};

static const key_spec domain_keys[] = {
	[DOMAIN_MIN] = { "min", hsph__scene_apply_vec3, DEF(domain_min), PARAM(HSPH_PARAM_DOMAIN), NULL },
	[DOMAIN_MAX] = { "max", hsph__scene_apply_vec3, DEF(domain_max), PARAM(HSPH_PARAM_DOMAIN), NULL },
	// hsph_world_def.periodic_axes: a set of axes (hsph__scene_apply_axes), no range.
	[DOMAIN_PERIODIC] = { "periodic", hsph__scene_apply_axes, DEF(periodic_axes), WORDS, NULL },
};

static const key_spec block_keys[] = {
	// A block outside the domain's coordinate range could never lie inside the domain.
	[BLOCK_MIN] = { "min", hsph__scene_apply_vec3, BLOCK(min), PARAM(HSPH_PARAM_DOMAIN), NULL },
	[BLOCK_MAX] = { "max", hsph__scene_apply_vec3, BLOCK(max), PARAM(HSPH_PARAM_DOMAIN), NULL },
	// Any float (the library checks that it is finite).
	[BLOCK_VELOCITY] = { "velocity", hsph__scene_apply_vec3, BLOCK(velocity), RANGE(-FLT_MAX, FLT_MAX, "m/s", 0, 0), NULL },
	[BLOCK_PHASE] = { "phase", hsph__scene_apply_phase_ref, SCENE_BLOCK(phase), WORDS, NULL },
};

// The ranges of the [phase], [emitter], [outlet] and [suction] keys are those the library enforces
// (hsph_world_add_phase(), src/sources.c), so that a scene that parses also builds.
static const key_spec phase_keys[] = {
	[PHASE_REST_DENSITY] = { "rest_density", hsph__scene_apply_float, PHASE(def.rest_density), PARAM(HSPH_PARAM_REST_DENSITY), NULL },
	[PHASE_VISCOSITY] = { "viscosity", hsph__scene_apply_float, PHASE(def.viscosity), PARAM(HSPH_PARAM_VISCOSITY), NULL },
};

static const key_spec emitter_keys[EMITTER_KEY_COUNT] = {
	[EMITTER_CENTER] = { "center", hsph__scene_apply_vec3, EMITTER(def.center), PARAM(HSPH_PARAM_DOMAIN), NULL },
	// Directions: any vector of floats (the library checks it is finite and not zero, the parser that
	// it is not 0 0 0).
	[EMITTER_DIRECTION] = { "direction", hsph__scene_apply_vec3, EMITTER(def.direction), RANGE(-1e6, 1e6, NULL, 0, 0), NULL },
	[EMITTER_RADIUS] = { "radius", hsph__scene_apply_float, EMITTER(def.radius), PARAM(HSPH_PARAM_EMITTER_RADIUS), NULL },
	[EMITTER_RATE] = { "rate", hsph__scene_apply_float, EMITTER(def.rate), PARAM(HSPH_PARAM_EMITTER_RATE), NULL },
	[EMITTER_WAVEFORM] = { "waveform", hsph__scene_apply_enum, EMITTER(def.waveform), WORDS, waveform_words },
	[EMITTER_HEART_RATE] = { "heart_rate", hsph__scene_apply_float, EMITTER(def.heart_rate), PARAM(HSPH_PARAM_EMITTER_HEART_RATE), NULL },
	[EMITTER_SYSTOLIC_RATIO] = { "systolic_ratio", hsph__scene_apply_float, EMITTER(def.systolic_ratio),
	                             PARAM(HSPH_PARAM_EMITTER_SYSTOLIC_RATIO), NULL },
	[EMITTER_SYSTOLIC_FRACTION] = { "systolic_fraction", hsph__scene_apply_float, EMITTER(def.systolic_fraction),
	                                PARAM(HSPH_PARAM_EMITTER_SYSTOLIC_FRACTION), NULL },
	[EMITTER_SPEED] = { "speed", hsph__scene_apply_float, EMITTER(def.speed), PARAM(HSPH_PARAM_EMITTER_SPEED), NULL },
	// A scene's clock starts at 0; the library takes any finite start and a stop after it, up to HSPH_NEVER.
	[EMITTER_START_TIME] = { "start_time", hsph__scene_apply_double, EMITTER(def.start_time), RANGE(0.0, 1e30, "s", 0, 1), NULL },
	[EMITTER_STOP_TIME] = { "stop_time", hsph__scene_apply_double, EMITTER(def.stop_time), RANGE(0.0, 1e30, "s", 1, 0), NULL },
	[EMITTER_PHASE] = { "phase", hsph__scene_apply_phase_ref, EMITTER(phase), WORDS, NULL },
};

static const key_spec outlet_keys[OUTLET_KEY_COUNT] = {
	[OUTLET_SHAPE] = { "shape", hsph__scene_apply_enum, OUTLET(def.shape), WORDS, outlet_shape_words },
	[OUTLET_MIN] = { "min", hsph__scene_apply_vec3, OUTLET(def.min), POSITION, NULL },
	[OUTLET_MAX] = { "max", hsph__scene_apply_vec3, OUTLET(def.max), POSITION, NULL },
	[OUTLET_CENTER] = { "center", hsph__scene_apply_vec3, OUTLET(def.center), POSITION, NULL },
	[OUTLET_RADIUS] = { "radius", hsph__scene_apply_float, OUTLET(def.radius), PARAM(HSPH_PARAM_OUTLET_RADIUS), NULL },
};

static const key_spec suction_keys[SUCTION_KEY_COUNT] = {
	[SUCTION_POSITION] = { "position", hsph__scene_apply_vec3, SUCTION(def.position), POSITION, NULL },
	// Any finite velocity and motion to the library; these bounds keep a scene's numbers sane.
	[SUCTION_VELOCITY] = { "velocity", hsph__scene_apply_vec3, SUCTION(def.velocity), RANGE(-1e4, 1e4, "m/s", 0, 0), NULL },
	[SUCTION_RADIUS] = { "radius", hsph__scene_apply_float, SUCTION(def.radius), PARAM(HSPH_PARAM_SUCTION_RADIUS), NULL },
	[SUCTION_INFLUENCE_RADIUS] = { "influence_radius", hsph__scene_apply_float, SUCTION(def.influence_radius),
	                               PARAM(HSPH_PARAM_SUCTION_INFLUENCE_RADIUS), NULL },
	[SUCTION_MAX_RATE] = { "max_rate", hsph__scene_apply_float, SUCTION(def.max_rate), PARAM(HSPH_PARAM_SUCTION_MAX_RATE), NULL },
	[SUCTION_DRAW_SPEED] = { "draw_speed", hsph__scene_apply_float, SUCTION(def.draw_speed), PARAM(HSPH_PARAM_SUCTION_DRAW_SPEED), NULL },
	[SUCTION_RELAXATION_TIME] = { "relaxation_time", hsph__scene_apply_float, SUCTION(def.relaxation_time),
	                              PARAM(HSPH_PARAM_SUCTION_RELAXATION_TIME), NULL },
	[SUCTION_MOTION_AMPLITUDE] = { "motion_amplitude", hsph__scene_apply_vec3, SUCTION(def.motion_amplitude),
	                               RANGE(-1e6, 1e6, "m", 0, 0), NULL },
	[SUCTION_MOTION_FREQUENCY] = { "motion_frequency", hsph__scene_apply_float, SUCTION(def.motion_frequency),
	                               PARAM(HSPH_PARAM_SUCTION_MOTION_FREQUENCY), NULL },
	[SUCTION_ACTIVE] = { "active", hsph__scene_apply_enum, SUCTION(def.active), WORDS, bool_words },
};

// The renderer (src/render/render.c, its own library) checks the same hsph_param ranges; up, light and
// background are the scene's own: a direction's components, and a colour's.
static const key_spec render_keys[RENDER_KEY_COUNT] = {
	[RENDER_WIDTH] = { "width", hsph__scene_apply_int, RENDER(width), PARAM(HSPH_PARAM_RENDER_WIDTH), NULL },
	[RENDER_HEIGHT] = { "height", hsph__scene_apply_int, RENDER(height), PARAM(HSPH_PARAM_RENDER_HEIGHT), NULL },
	[RENDER_EYE] = { "eye", hsph__scene_apply_vec3, RENDER(eye), POSITION, NULL },
	[RENDER_TARGET] = { "target", hsph__scene_apply_vec3, RENDER(target), POSITION, NULL },
	[RENDER_UP] = { "up", hsph__scene_apply_vec3, RENDER(up), RANGE(-1e6, 1e6, NULL, 0, 0), NULL },
	[RENDER_FOV] = { "fov", hsph__scene_apply_float, RENDER(fov), PARAM(HSPH_PARAM_RENDER_FOV), NULL },
	[RENDER_BACKGROUND] = { "background", hsph__scene_apply_vec3, RENDER(background), RANGE(0, 1, NULL, 0, 0), NULL },
	[RENDER_LIGHT] = { "light", hsph__scene_apply_vec3, RENDER(light_direction), RANGE(-1e6, 1e6, NULL, 0, 0), NULL },
	[RENDER_AMBIENT] = { "ambient", hsph__scene_apply_float, RENDER(ambient), PARAM(HSPH_PARAM_RENDER_AMBIENT), NULL },
	[RENDER_COLOR_BY] = { "color_by", hsph__scene_apply_enum, RENDER(color_by), WORDS, color_by_words },
	[RENDER_SPEED_MAX] = { "speed_max", hsph__scene_apply_float, RENDER(speed_max), PARAM(HSPH_PARAM_RENDER_SPEED_MAX), NULL },
	[RENDER_PARTICLE_RADIUS] = { "particle_radius", hsph__scene_apply_float, RENDER(particle_radius), PARAM(HSPH_PARAM_RENDER_PARTICLE_RADIUS),
	                             NULL },
	[RENDER_MESH_OPACITY] = { "mesh_opacity", hsph__scene_apply_float, RENDER(mesh_opacity), PARAM(HSPH_PARAM_RENDER_MESH_OPACITY), NULL },
	[RENDER_PARTICLES] = { "particles", hsph__scene_apply_enum, RENDER(draw_particles), WORDS, bool_words },
	[RENDER_SURFACE] = { "surface", hsph__scene_apply_enum, RENDER(draw_surface), WORDS, bool_words },
	[RENDER_MESHES] = { "meshes", hsph__scene_apply_enum, RENDER(draw_meshes), WORDS, bool_words },
	[RENDER_BOX] = { "box", hsph__scene_apply_enum, RENDER(draw_box), WORDS, bool_words },
	[RENDER_TEXT] = { "text", hsph__scene_apply_enum, RENDER(draw_text), WORDS, bool_words },
};

// The ranges of the material and solver keys are those hsph_world_add_mesh() enforces (src/fem.c).
static const key_spec mesh_keys[MESH_KEY_COUNT] = {
	[MESH_FILE] = { "file", hsph__scene_apply_mesh_file, MESH(file), WORDS, NULL },
	[MESH_GENERATOR] = { "generator", hsph__scene_apply_enum, MESH(generator), WORDS, generator_words },
	[MESH_MIN] = { "min", hsph__scene_apply_vec3, MESH(box.min), POSITION, NULL },
	[MESH_MAX] = { "max", hsph__scene_apply_vec3, MESH(box.max), POSITION, NULL },
	// The generators' geometry (hsph_mesh_generate_box/tube(), src/tissue/mesh.c) is not a tunable: the
	// generators check counts of at least 1 (3 around) and lengths in (0, 1e6) m, the parser also caps
	// the counts so that a typo does not ask for billions of tetrahedra.
	[MESH_CELLS] = { "cells", hsph__scene_apply_uint3, MESH(box.cells), RANGE(1, 1000, NULL, 0, 0), NULL },
	[MESH_ORIGIN] = { "origin", hsph__scene_apply_vec3, MESH(tube.origin), POSITION, NULL },
	[MESH_INNER_RADIUS] = { "inner_radius", hsph__scene_apply_float, MESH(tube.inner_radius), RANGE(0.0, 1e6, "m", 1, 1), NULL },
	[MESH_WALL_THICKNESS] = { "wall_thickness", hsph__scene_apply_float, MESH(tube.wall_thickness), RANGE(0.0, 1e6, "m", 1, 1),
	                          NULL },
	[MESH_LENGTH] = { "length", hsph__scene_apply_float, MESH(tube.length), RANGE(0.0, 1e6, "m", 1, 1), NULL },
	[MESH_SEGMENTS_AROUND] = { "segments_around", hsph__scene_apply_uint, MESH(tube.segments_around), RANGE(3, 10000, NULL, 0, 0),
	                           NULL },
	[MESH_SEGMENTS_ALONG] = { "segments_along", hsph__scene_apply_uint, MESH(tube.segments_along), RANGE(1, 10000, NULL, 0, 0),
	                          NULL },
	[MESH_LAYERS] = { "layers", hsph__scene_apply_uint, MESH(tube.layers), RANGE(1, 1000, NULL, 0, 0), NULL },
	[MESH_YOUNG] = { "young", hsph__scene_apply_float, MESH(def.young), PARAM(HSPH_PARAM_MESH_YOUNG), NULL },
	[MESH_POISSON] = { "poisson", hsph__scene_apply_float, MESH(def.poisson), PARAM(HSPH_PARAM_MESH_POISSON), NULL },
	[MESH_DENSITY] = { "density", hsph__scene_apply_float, MESH(def.density), PARAM(HSPH_PARAM_MESH_DENSITY), NULL },
	[MESH_DAMPING_MASS] = { "damping_mass", hsph__scene_apply_float, MESH(def.damping_mass), PARAM(HSPH_PARAM_MESH_DAMPING_MASS), NULL },
	[MESH_DAMPING_STIFFNESS] = { "damping_stiffness", hsph__scene_apply_float, MESH(def.damping_stiffness), PARAM(HSPH_PARAM_MESH_DAMPING_STIFFNESS), NULL },
	[MESH_ROTATION] = { "rotation", hsph__scene_apply_enum, MESH(def.rotation), WORDS, rotation_words },
	[MESH_CG_TOLERANCE] = { "cg_tolerance", hsph__scene_apply_float, MESH(def.cg_tolerance), PARAM(HSPH_PARAM_MESH_CG_TOLERANCE), NULL },
	[MESH_CG_MAX_ITERATIONS] = { "cg_max_iterations", hsph__scene_apply_uint, MESH(def.cg_max_iterations), PARAM(HSPH_PARAM_MESH_CG_MAX_ITERATIONS), NULL },
	[MESH_PLASTIC_YIELD] = { "plastic_yield", hsph__scene_apply_float, MESH(def.plastic_yield), PARAM(HSPH_PARAM_MESH_PLASTIC_YIELD), NULL },
	[MESH_PLASTIC_CREEP] = { "plastic_creep", hsph__scene_apply_float, MESH(def.plastic_creep), PARAM(HSPH_PARAM_MESH_PLASTIC_CREEP),
	                         NULL },
	[MESH_PLASTIC_MAX] = { "plastic_max", hsph__scene_apply_float, MESH(def.plastic_max), PARAM(HSPH_PARAM_MESH_PLASTIC_MAX), NULL },
	[MESH_STEP_INTERVAL] = { "step_interval", hsph__scene_apply_float, MESH(def.step_interval), PARAM(HSPH_PARAM_MESH_STEP_INTERVAL),
	                         NULL },
	[MESH_RIGID] = { "rigid", hsph__scene_apply_enum, MESH(def.rigid), WORDS, bool_words },
	[MESH_FIXED] = { "fixed", hsph__scene_apply_fixed_box, TARGET_MESH, 0, POSITION, NULL },
	[MESH_WOUND] = { "wound", hsph__scene_apply_fixed_box, TARGET_MESH, 0, POSITION, NULL },
	[MESH_COUPLING] = { "coupling", hsph__scene_apply_enum, MESH(coupling.enabled), WORDS, bool_words },
	[MESH_ADHESION] = { "adhesion", hsph__scene_apply_float, MESH(coupling.adhesion), PARAM(HSPH_PARAM_COUPLING_ADHESION), NULL },
	[MESH_REPULSION] = { "repulsion", hsph__scene_apply_float, MESH(coupling.repulsion), PARAM(HSPH_PARAM_COUPLING_REPULSION), NULL },
	[MESH_FRICTION] = { "friction", hsph__scene_apply_float, MESH(coupling.friction), PARAM(HSPH_PARAM_COUPLING_FRICTION), NULL },
	[MESH_PSEUDO_SPACING] = { "pseudo_spacing", hsph__scene_apply_float, MESH(coupling.pseudo_spacing), PARAM(HSPH_PARAM_COUPLING_PSEUDO_SPACING),
	                          NULL },
};

// [plugin NAME]: `path` is ours; every other key belongs to the plugin (apply_plugin_setting).
static const key_spec plugin_keys[] = {
	{ "path", hsph__scene_apply_plugin_path, TARGET_PARSER, 0, WORDS, NULL },
};

const section_spec hsph__scene_sections[] = {
	{ "simulation", 0, simulation_keys, COUNT(simulation_keys), NULL, NULL },
	{ "fluid", 0, fluid_keys, COUNT(fluid_keys), NULL, finish_fluid },
	{ "domain", 0, domain_keys, COUNT(domain_keys), NULL, finish_domain },
	{ "block", 1, block_keys, COUNT(block_keys), begin_block, finish_block },
	{ "mesh", 1, mesh_keys, COUNT(mesh_keys), begin_mesh, finish_mesh },
	{ "render", 0, render_keys, COUNT(render_keys), NULL, finish_render },
	{ "phase", 1, phase_keys, COUNT(phase_keys), begin_phase, NULL },
	{ "emitter", 1, emitter_keys, COUNT(emitter_keys), begin_emitter, finish_emitter },
	{ "outlet", 1, outlet_keys, COUNT(outlet_keys), begin_outlet, finish_outlet },
	{ "suction", 1, suction_keys, COUNT(suction_keys), begin_suction, finish_suction },
	{ "plugin", 1, plugin_keys, COUNT(plugin_keys), hsph__scene_begin_plugin, hsph__scene_finish_plugin },
};

const size_t hsph__scene_section_count = COUNT(hsph__scene_sections);

// key_line[] must hold every key of the largest section.
typedef char max_keys_fits_simulation[COUNT(simulation_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_fluid[COUNT(fluid_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_domain[COUNT(domain_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_block[COUNT(block_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_mesh[COUNT(mesh_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_render[COUNT(render_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_emitter[COUNT(emitter_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_outlet[COUNT(outlet_keys) <= MAX_KEYS ? 1 : -1];
typedef char max_keys_fits_suction[COUNT(suction_keys) <= MAX_KEYS ? 1 : -1];
