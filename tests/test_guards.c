// The one set of misuse guards (src/world/world.h: GUARD_*; include/hemosph/host.h: misuse). Every
// public function that takes a world is called with a NULL handle, every one that changes the world
// from inside a step callback, and every one that is not "callback-safe" or is a per-step input from
// inside the step itself (the acceleration field runs during the step's passes). Each must call the
// host's misuse handler once, naming itself, return the documented code, and leave the world usable.
// tests/abi/symbols.txt lists every exported function: each must be covered here or listed as taking
// no world, so a new public function cannot be added without its guard being tested.
#include <check.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/coupling.h"
#include "hemosph/hemosph.h"
#include "hemosph/host.h"
#include "hemosph/io.h"
#include "hemosph/plugin.h"
#include "hemosph/sources.h"
#include "hemosph/surface.h"
#include "suites.h"
#include "test_util.h"

#define DX 0.005f

// A world with one of everything a public function can name.
typedef struct fixture {
	hsph_world *w;
	hsph_mesh_data mesh_data;
	hsph_mesh_def mesh_def;
	hsph_mesh_id mesh;
	hsph_phase_def phase_def;
	hsph_block_def block_def;
	hsph_tool_def tool_def;
	hsph_emitter_def emitter_def;
	hsph_outlet_def outlet_def;
	hsph_suction_def suction_def;
	hsph_surface_def surface_def;
	hsph_coupling_def coupling_def;
	hsph_surface *surface;
	hsph_tool_id tool;
	hsph_emitter_id emitter;
	hsph_outlet_id outlet;
	hsph_suction_id suction;
	hsph_host_surface_id host_surface;
	uint32_t attribute, callback;
	uint32_t particle_id;
	float lo[3], hi[3], point[3], host_vertices[9];
	uint32_t host_triangle[3];
	char vtk_path[64];
} fixture;

// How a function is guarded (world.h): READ functions take a const world and use GUARD_WORLD only;
// MUTABLE ones are refused during a step and inside a step callback; OUTSIDE_STEP ones (callback-safe,
// or per-step inputs) are refused during a step only. THROUGH functions (io.h) take a world but reach
// it only through public getters, whose guard reports the misuse under the getter's name.
enum { READ, MUTABLE, OUTSIDE_STEP, THROUGH };

typedef hsph_result call_fn(hsph_world *w, fixture *f);

typedef struct entry {
	const char *name;
	int kind;
	call_fn *call;
} entry;

// A wrapper that calls `fn` with these arguments (w: the handle under test, f: the fixture).
#define WRAP(fn, ...)                                                                                \
	static hsph_result call_##fn(hsph_world *w, fixture *f)                                          \
	{                                                                                                \
		(void)w;                                                                                     \
		(void)f;                                                                                     \
		return fn(__VA_ARGS__);                                                                      \
	}
// ...that passes its own `type` to write to, with its size, after the arguments.
#define WRAP_OUT(fn, type, ...)                                                                      \
	static hsph_result call_##fn(hsph_world *w, fixture *f)                                          \
	{                                                                                                \
		(void)w;                                                                                     \
		(void)f;                                                                                     \
		type out;                                                                                    \
		return fn(__VA_ARGS__, &out, sizeof out);                                                    \
	}
// ...of a function that returns a value instead of a result: HSPH_ERROR_INVALID_ARGUMENT stands for
// the value it gives a NULL handle (`is_null` completes the test of its return value).
#define WRAP_VALUE(fn, is_null, ...)                                                                 \
	static hsph_result call_##fn(hsph_world *w, fixture *f)                                          \
	{                                                                                                \
		(void)w;                                                                                     \
		(void)f;                                                                                     \
		return fn(__VA_ARGS__) is_null ? HSPH_ERROR_INVALID_ARGUMENT : HSPH_OK;                      \
	}
#define ENTRY(fn, kind) { #fn, kind, call_##fn }

static void no_step(hsph_world *world, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)world, (void)phase, (void)time, (void)dt, (void)user;
}

static const hsph_plugin_descriptor *no_plugin(const hsph_plugin_api *api)
{
	(void)api;
	return NULL;
}

// hemosph.h
WRAP(hsph_world_set_num_threads, w, 1)
WRAP(hsph_world_set_domain, w, f->lo, f->hi)
WRAP(hsph_world_add_phase, w, &f->phase_def, NULL)
WRAP(hsph_world_add_block, w, &f->block_def, NULL)
WRAP(hsph_world_add_particles, w, 1, f->point, NULL, NULL)
WRAP(hsph_world_remove_particles, w, 1, &f->particle_id)
WRAP(hsph_world_step, w, 1e-4)
WRAP(hsph_world_step_toward, w, 1.0)
WRAP(hsph_world_advance, w, 1e-4, 10, NULL)
WRAP_OUT(hsph_world_get_particles, hsph_particle_view, w)
WRAP(hsph_world_wrap_points, w, f->point, 1)
WRAP_OUT(hsph_world_get_step_stats, hsph_step_stats, w)
WRAP_OUT(hsph_world_get_info, hsph_world_info, w)
WRAP_OUT(hsph_world_get_failure, hsph_failure_info, w)
static hsph_result call_hsph_world_last_error(hsph_world *w, fixture *f)
{
	(void)f;
	return strcmp(hsph_world_last_error(w), "invalid world handle") == 0 ? HSPH_ERROR_INVALID_ARGUMENT : HSPH_OK;
}
WRAP(hsph_world_step_begin, w, 1e-4)
WRAP(hsph_world_advance_begin, w, 1e-4, 10)
WRAP(hsph_world_step_end, w)
static hsph_result call_hsph_world_acquire_frame(hsph_world *w, fixture *f)
{
	(void)f;
	hsph_particle_frame frame;
	hsph_result r = hsph_world_acquire_frame(w, &frame, sizeof frame);
	if (r == HSPH_OK)
		hsph_world_release_frame(w, &frame);
	return r;
}
static hsph_result call_hsph_world_release_frame(hsph_world *w, fixture *f)
{
	(void)f;
	hsph_particle_frame frame;
	memset(&frame, 0, sizeof frame); // holds nothing: a no-op on a live world
	return hsph_world_release_frame(w, &frame);
}
WRAP_VALUE(hsph_world_time, == 0.0, w)
WRAP_VALUE(hsph_world_mesh_count, == 0, w)
WRAP_VALUE(hsph_world_mesh_at, .index == 0, w, 0)
WRAP_VALUE(hsph_world_plugin_count, == 0, w)
WRAP_VALUE(hsph_world_emitter_at, .index == 0, w, 0)
WRAP_VALUE(hsph_world_outlet_at, .index == 0, w, 0)
WRAP_VALUE(hsph_world_suction_at, .index == 0, w, 0)

// host.h
WRAP(hsph_world_set_task_system, w, NULL, NULL, 0, NULL)
WRAP(hsph_world_add_step_callback, w, HSPH_STEP_POST, no_step, NULL, NULL)
WRAP(hsph_world_remove_step_callback, w, f->callback)
WRAP(hsph_world_set_acceleration_field, w, NULL, NULL)
WRAP(hsph_world_add_attribute, w, "another", 0.0f, NULL)
WRAP(hsph_world_find_attribute, w, "age", NULL)
static hsph_result call_hsph_world_attribute_values(hsph_world *w, fixture *f)
{
	float *values;
	return hsph_world_attribute_values(w, f->attribute, &values, NULL);
}
static hsph_result call_hsph_world_viscosity_values(hsph_world *w, fixture *f)
{
	(void)f;
	float *values;
	return hsph_world_viscosity_values(w, &values, NULL);
}
WRAP(hsph_world_add_tool, w, &f->tool_def, NULL)
WRAP(hsph_tool_set_pose, w, f->tool, f->tool_def.position, NULL, NULL, NULL)
WRAP_OUT(hsph_tool_get_feedback, hsph_tool_feedback, w, f->tool)
static hsph_result call_hsph_world_query_box(hsph_world *w, fixture *f)
{
	size_t n;
	return hsph_world_query_box(w, f->lo, f->hi, NULL, 0, &n);
}
WRAP_OUT(hsph_world_phase_summary, hsph_phase_summary, w, 0)
static hsph_result call_hsph_mesh_wetted_area(hsph_world *w, fixture *f)
{
	double area;
	return hsph_mesh_wetted_area(w, f->mesh, 0.0f, &area, NULL);
}

// mesh.h
WRAP(hsph_world_add_mesh, w, &f->mesh_def, NULL)
WRAP(hsph_mesh_fix_nodes_in_box, w, f->mesh, f->lo, f->lo, 1, NULL)
WRAP(hsph_mesh_move_fixed_nodes, w, f->mesh, 0, NULL, NULL)
WRAP(hsph_mesh_add_node_forces, w, f->mesh, 0, NULL, NULL)
WRAP(hsph_mesh_set_parameters, w, f->mesh, &f->mesh_def)
WRAP_OUT(hsph_mesh_get_view, hsph_mesh_view, w, f->mesh)
WRAP_OUT(hsph_mesh_get_stats, hsph_mesh_stats, w, f->mesh)

// plugin.h
WRAP(hsph_world_load_plugin, w, "./no-such-plugin.so", NULL, NULL)
WRAP(hsph_world_add_plugin, w, no_plugin, NULL, NULL)
WRAP(hsph_world_plugin_info, w, 0, NULL, NULL, NULL)
static hsph_result call_hsph_world_plugin_value(hsph_world *w, fixture *f)
{
	(void)f;
	double v;
	return hsph_world_plugin_value(w, "none", "none", &v);
}

// sources.h
WRAP(hsph_world_add_emitter, w, &f->emitter_def, NULL)
WRAP(hsph_world_add_outlet, w, &f->outlet_def, NULL)
WRAP(hsph_world_add_suction, w, &f->suction_def, NULL)
WRAP(hsph_suction_set_pose, w, f->suction, f->suction_def.position, NULL)
WRAP(hsph_suction_set_active, w, f->suction, 1)
WRAP(hsph_emitter_set_rate, w, f->emitter, 0.0)
WRAP_OUT(hsph_emitter_get_stats, hsph_emitter_stats, w, f->emitter)
WRAP_OUT(hsph_outlet_get_stats, hsph_sink_stats, w, f->outlet, HSPH_ALL_PHASES)
WRAP_OUT(hsph_suction_get_stats, hsph_sink_stats, w, f->suction, HSPH_ALL_PHASES)
WRAP_OUT(hsph_world_get_volume_stats, hsph_volume_stats, w, HSPH_ALL_PHASES)

// surface.h
WRAP(hsph_world_extract_surface, w, &f->surface_def, f->surface)
static hsph_result call_hsph_world_get_surface_iso(hsph_world *w, fixture *f)
{
	(void)f;
	float iso;
	return hsph_world_get_surface_iso(w, &iso);
}

// io.h
WRAP(hsph_vtk_write_particles, w, f->vtk_path, NULL, 0)
WRAP(hsph_vtk_write_mesh, w, f->mesh, f->vtk_path, NULL, 0)
WRAP(hsph_vtp_write_particles, w, f->vtk_path, NULL, 0)
WRAP(hsph_vtu_write_particles, w, f->vtk_path, NULL, 0)
WRAP(hsph_vtu_write_mesh, w, f->mesh, f->vtk_path, NULL, 0)

// coupling.h and the host surfaces of host.h (src/boundary/coupling.c)
WRAP(hsph_mesh_set_coupling, w, f->mesh, &f->coupling_def)
WRAP(hsph_mesh_open_wound, w, f->mesh, f->lo, f->lo, NULL)
WRAP_OUT(hsph_mesh_get_coupling_stats, hsph_coupling_stats, w, f->mesh)
WRAP(hsph_world_add_host_surface, w, 3, f->host_vertices, 1, f->host_triangle, NULL)
WRAP(hsph_host_surface_update, w, f->host_surface, f->host_vertices, NULL)
static hsph_result call_hsph_host_surface_forces(hsph_world *w, fixture *f)
{
	const float *forces;
	return hsph_host_surface_forces(w, f->host_surface, &forces, NULL);
}

static const entry guarded[] = {
	ENTRY(hsph_world_last_error, READ),
	ENTRY(hsph_world_set_num_threads, MUTABLE),
	ENTRY(hsph_world_set_domain, MUTABLE),
	ENTRY(hsph_world_add_phase, MUTABLE),
	ENTRY(hsph_world_add_block, MUTABLE),
	ENTRY(hsph_world_add_particles, MUTABLE),
	ENTRY(hsph_world_remove_particles, MUTABLE),
	ENTRY(hsph_world_get_particles, READ),
	ENTRY(hsph_world_wrap_points, READ),
	ENTRY(hsph_world_step, MUTABLE),
	ENTRY(hsph_world_step_toward, MUTABLE),
	ENTRY(hsph_world_advance, MUTABLE),
	ENTRY(hsph_world_step_begin, MUTABLE),
	ENTRY(hsph_world_advance_begin, MUTABLE),
	ENTRY(hsph_world_step_end, MUTABLE),
	ENTRY(hsph_world_acquire_frame, READ),
	ENTRY(hsph_world_release_frame, READ),
	ENTRY(hsph_world_time, READ),
	ENTRY(hsph_world_get_step_stats, READ),
	ENTRY(hsph_world_get_info, READ),
	ENTRY(hsph_world_get_failure, READ),
	ENTRY(hsph_world_set_task_system, MUTABLE),
	ENTRY(hsph_world_add_step_callback, MUTABLE),
	ENTRY(hsph_world_remove_step_callback, MUTABLE),
	ENTRY(hsph_world_set_acceleration_field, MUTABLE),
	ENTRY(hsph_world_add_attribute, MUTABLE),
	ENTRY(hsph_world_find_attribute, READ),
	ENTRY(hsph_world_attribute_values, OUTSIDE_STEP),
	ENTRY(hsph_world_viscosity_values, OUTSIDE_STEP),
	ENTRY(hsph_world_add_tool, MUTABLE),
	ENTRY(hsph_tool_set_pose, OUTSIDE_STEP),
	ENTRY(hsph_tool_get_feedback, READ),
	ENTRY(hsph_world_query_box, READ),
	ENTRY(hsph_world_phase_summary, READ),
	ENTRY(hsph_mesh_wetted_area, READ),
	ENTRY(hsph_world_add_mesh, MUTABLE),
	ENTRY(hsph_world_mesh_count, READ),
	ENTRY(hsph_world_mesh_at, READ),
	ENTRY(hsph_world_emitter_at, READ),
	ENTRY(hsph_world_outlet_at, READ),
	ENTRY(hsph_world_suction_at, READ),
	ENTRY(hsph_mesh_fix_nodes_in_box, OUTSIDE_STEP),
	ENTRY(hsph_mesh_move_fixed_nodes, OUTSIDE_STEP),
	ENTRY(hsph_mesh_add_node_forces, OUTSIDE_STEP),
	ENTRY(hsph_mesh_set_parameters, OUTSIDE_STEP),
	ENTRY(hsph_mesh_get_view, READ),
	ENTRY(hsph_mesh_get_stats, READ),
	ENTRY(hsph_world_load_plugin, MUTABLE),
	ENTRY(hsph_world_add_plugin, MUTABLE),
	ENTRY(hsph_world_plugin_count, READ),
	ENTRY(hsph_world_plugin_info, READ),
	ENTRY(hsph_world_plugin_value, READ),
	ENTRY(hsph_world_add_emitter, MUTABLE),
	ENTRY(hsph_world_add_outlet, MUTABLE),
	ENTRY(hsph_world_add_suction, MUTABLE),
	ENTRY(hsph_suction_set_pose, OUTSIDE_STEP),
	ENTRY(hsph_suction_set_active, OUTSIDE_STEP),
	ENTRY(hsph_emitter_set_rate, OUTSIDE_STEP),
	ENTRY(hsph_emitter_get_stats, READ),
	ENTRY(hsph_outlet_get_stats, READ),
	ENTRY(hsph_suction_get_stats, READ),
	ENTRY(hsph_world_get_volume_stats, READ),
	ENTRY(hsph_world_extract_surface, OUTSIDE_STEP),
	ENTRY(hsph_world_get_surface_iso, READ),
	ENTRY(hsph_vtk_write_particles, THROUGH),
	ENTRY(hsph_vtk_write_mesh, THROUGH),
	ENTRY(hsph_vtp_write_particles, THROUGH),
	ENTRY(hsph_vtu_write_particles, THROUGH),
	ENTRY(hsph_vtu_write_mesh, THROUGH),
	ENTRY(hsph_mesh_set_coupling, OUTSIDE_STEP),
	ENTRY(hsph_mesh_open_wound, OUTSIDE_STEP),
	ENTRY(hsph_mesh_get_coupling_stats, READ),
	ENTRY(hsph_world_add_host_surface, MUTABLE),
	ENTRY(hsph_host_surface_update, OUTSIDE_STEP),
	ENTRY(hsph_host_surface_forces, READ),
};

// Exported functions that take no world handle (definitions, meshes and scenes as data, files,
// process-wide hooks), and hsph_world_destroy, tested on its own below.
static const char *const no_world[] = {
	"hsph_block_def_init", "hsph_coupling_def_init", "hsph_emitter_def_init", "hsph_mesh_boundary", "hsph_mesh_data_free",
	"hsph_mesh_def_init", "hsph_mesh_generate_box", "hsph_mesh_generate_tube", "hsph_mesh_read_tetgen",
	"hsph_outlet_def_init", "hsph_param_get_flags", "hsph_param_get_info", "hsph_particle_dump_free", "hsph_phase_def_init",
	"hsph_plugin_abi_version", "hsph_ply_read_surface", "hsph_ply_write_surface", "hsph_read_particles",
	"hsph_render_settings_init", "hsph_result_string", "hsph_series_add", "hsph_series_close", "hsph_series_count",
	"hsph_series_open",
	"hsph_scene_block_count", "hsph_scene_create_world", "hsph_scene_create_world_limited",
	"hsph_scene_destroy", "hsph_scene_get_block", "hsph_scene_get_render_settings",
	"hsph_scene_get_run_settings", "hsph_scene_limits_init", "hsph_scene_load", "hsph_scene_mesh_count",
	"hsph_scene_parse", "hsph_scene_world_def", "hsph_set_allocator", "hsph_set_log",
	"hsph_set_misuse_handler", "hsph_stats_csv_close", "hsph_stats_csv_open", "hsph_stats_csv_write",
	"hsph_suction_def_init", "hsph_surface_create", "hsph_surface_def_init", "hsph_surface_destroy", "hsph_surface_dump_free",
	"hsph_surface_get_view", "hsph_tool_def_init", "hsph_version_number", "hsph_version_string",
	"hsph_vtk_read_mesh", "hsph_vtk_read_particles", "hsph_vtp_read_particles", "hsph_vtu_read_mesh", "hsph_world_create", "hsph_world_def_init",
	"hsph_world_destroy",
};

#define COUNT(a) (sizeof(a) / sizeof((a)[0]))

// The entries to drive.
static size_t entries(const entry **out)
{
	*out = guarded;
	return COUNT(guarded);
}

// What the misuse handler heard since the last reset.
typedef struct misuse_log {
	int calls;
	char function[96];
} misuse_log;

static misuse_log heard;

static void on_misuse(const char *function, const char *message, void *user)
{
	(void)message;
	misuse_log *log = user;
	log->calls++;
	snprintf(log->function, sizeof log->function, "%s", function ? function : "(null)");
}

static void reset_heard(void)
{
	memset(&heard, 0, sizeof heard);
}

static void fixture_make(fixture *f)
{
	memset(f, 0, sizeof *f);
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.surface_tension = 0.0f;
	def.num_threads = 1;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.06f;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &f->w, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_world *w = f->w;
	for (int a = 0; a < 3; ++a) {
		f->lo[a] = 0.0f;
		f->hi[a] = 0.06f;
		f->point[a] = 0.05f;
	}
	hsph_block_def_init(&f->block_def, sizeof f->block_def);
	for (int a = 0; a < 3; ++a) {
		f->block_def.min[a] = 0.01f;
		f->block_def.max[a] = 0.03f;
	}
	ck_assert_msg(hsph_world_add_block(w, &f->block_def, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(w, &v, sizeof v), HSPH_OK);
	ck_assert_uint_gt(v.count, 0);
	f->particle_id = v.id[0];
	hsph_phase_def_init(&f->phase_def, sizeof f->phase_def);
	f->phase_def.name = "saline";

	hsph_box_mesh_params bp = { { 0.04f, 0.0f, 0.04f }, { 0.05f, 0.01f, 0.05f }, { 1, 1, 1 } };
	ck_assert_msg(hsph_mesh_generate_box(&bp, &f->mesh_data, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_def_init(&f->mesh_def, sizeof f->mesh_def);
	f->mesh_def.node_count = f->mesh_data.node_count;
	f->mesh_def.nodes = f->mesh_data.nodes;
	f->mesh_def.tet_count = f->mesh_data.tet_count;
	f->mesh_def.tets = f->mesh_data.tets;
	ck_assert_msg(hsph_world_add_mesh(w, &f->mesh_def, &f->mesh) == HSPH_OK, "%s", hsph_world_last_error(w));
	f->mesh_def.name = "another"; // what hsph_world_add_mesh would add next
	hsph_coupling_def_init(&f->coupling_def, sizeof f->coupling_def);

	hsph_tool_def_init(&f->tool_def, sizeof f->tool_def);
	for (int a = 0; a < 3; ++a)
		f->tool_def.position[a] = 0.05f;
	ck_assert_msg(hsph_world_add_tool(w, &f->tool_def, &f->tool) == HSPH_OK, "%s", hsph_world_last_error(w));

	hsph_emitter_def_init(&f->emitter_def, sizeof f->emitter_def);
	f->emitter_def.center[0] = f->emitter_def.center[2] = 0.02f;
	f->emitter_def.center[1] = 0.05f;
	f->emitter_def.direction[1] = -1.0f;
	f->emitter_def.radius = 2.5f * DX;
	f->emitter_def.rate = 0.0f;
	ck_assert_msg(hsph_world_add_emitter(w, &f->emitter_def, &f->emitter) == HSPH_OK, "%s", hsph_world_last_error(w));
	hsph_outlet_def_init(&f->outlet_def, sizeof f->outlet_def);
	f->outlet_def.max[0] = f->outlet_def.max[1] = f->outlet_def.max[2] = 0.004f;
	ck_assert_msg(hsph_world_add_outlet(w, &f->outlet_def, &f->outlet) == HSPH_OK, "%s", hsph_world_last_error(w));
	hsph_suction_def_init(&f->suction_def, sizeof f->suction_def);
	f->suction_def.position[0] = f->suction_def.position[2] = 0.05f;
	f->suction_def.position[1] = 0.03f;
	f->suction_def.radius = 0.003f;
	ck_assert_msg(hsph_world_add_suction(w, &f->suction_def, &f->suction) == HSPH_OK, "%s", hsph_world_last_error(w));

	ck_assert_int_eq(hsph_world_add_attribute(w, "age", 0.0f, &f->attribute), HSPH_OK);
	ck_assert_int_eq(hsph_world_add_step_callback(w, HSPH_STEP_POST, no_step, NULL, &f->callback), HSPH_OK);
	const float tri[9] = { 0.001f, 0.055f, 0.001f, 0.005f, 0.055f, 0.001f, 0.001f, 0.055f, 0.005f };
	memcpy(f->host_vertices, tri, sizeof tri);
	f->host_triangle[0] = 0, f->host_triangle[1] = 1, f->host_triangle[2] = 2;
	ck_assert_msg(hsph_world_add_host_surface(w, 3, f->host_vertices, 1, f->host_triangle, &f->host_surface) == HSPH_OK,
	              "%s", hsph_world_last_error(w));
	hsph_surface_def_init(&f->surface_def, sizeof f->surface_def);
	ck_assert_int_eq(hsph_surface_create(&f->surface), HSPH_OK);
	snprintf(f->vtk_path, sizeof f->vtk_path, "/nonexistent-dir/guards.vtk");
}

static void fixture_free(fixture *f)
{
	hsph_surface_destroy(f->surface);
	hsph_world_destroy(f->w);
	hsph_mesh_data_free(&f->mesh_data);
}

// The world still steps, and its particles are where the fixture put them (none added or removed).
static void check_usable(fixture *f, size_t particles)
{
	test_step_ok(f->w, 1e-4);
	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(f->w, &v, sizeof v), HSPH_OK);
	ck_assert_uint_eq(v.count, particles);
	ck_assert_uint_eq(hsph_world_mesh_count(f->w), 1);
}

static size_t particle_count(const hsph_world *w)
{
	hsph_particle_view v;
	ck_assert_int_eq(hsph_world_get_particles(w, &v, sizeof v), HSPH_OK);
	return v.count;
}

START_TEST(test_null_handle_is_misuse)
{
	fixture f;
	fixture_make(&f);
	hsph_set_misuse_handler(on_misuse, &heard);
	const entry *e;
	size_t n = entries(&e);
	for (size_t k = 0; k < n; ++k) {
		reset_heard();
		hsph_result r = e[k].call(NULL, &f);
		if (e[k].kind == THROUGH) {
			// Reported by the getter it calls first, under that getter's name.
			ck_assert_msg(r != HSPH_OK && heard.calls >= 1, "%s(NULL): %s, %d misuse calls", e[k].name,
			              hsph_result_string(r), heard.calls);
			ck_assert_msg(strncmp(heard.function, "hsph_", 5) == 0, "%s(NULL): misuse from %s", e[k].name, heard.function);
			continue;
		}
		ck_assert_msg(r == HSPH_ERROR_INVALID_ARGUMENT, "%s(NULL) gave %s", e[k].name, hsph_result_string(r));
		ck_assert_msg(heard.calls == 1, "%s(NULL): the misuse handler was called %d times", e[k].name, heard.calls);
		ck_assert_msg(strcmp(heard.function, e[k].name) == 0, "%s(NULL): the handler heard of %s", e[k].name,
		              heard.function);
	}
	// Destroying NULL is a no-op (sqlite3_close(NULL)), not misuse.
	reset_heard();
	hsph_world_destroy(NULL);
	ck_assert_int_eq(heard.calls, 0);
	hsph_set_misuse_handler(NULL, NULL);
	check_usable(&f, particle_count(f.w));
	fixture_free(&f);
}
END_TEST

// What one call from inside a callback gave.
typedef struct outcome {
	hsph_result result;
	int calls;
	char function[96];
	int error_names_it; // last_error names the function
} outcome;

typedef struct inside_run {
	fixture *f;
	const entry *e;
	size_t n;
	int done;
	outcome got[COUNT(guarded)];
	outcome destroy;
} inside_run;

static void call_all(inside_run *run)
{
	for (size_t k = 0; k < run->n; ++k) {
		if (run->e[k].kind == THROUGH)
			continue; // files: nothing of the world's state to refuse
		reset_heard();
		outcome *o = &run->got[k];
		o->result = run->e[k].call(run->f->w, run->f);
		o->calls = heard.calls;
		memcpy(o->function, heard.function, sizeof o->function);
		o->error_names_it = strstr(hsph_world_last_error(run->f->w), run->e[k].name) != NULL;
	}
}

static void call_from_callback(hsph_world *w, hsph_step_phase phase, double time, double dt, void *user)
{
	(void)w, (void)phase, (void)time, (void)dt;
	inside_run *run = user;
	if (run->done++)
		return;
	call_all(run);
	reset_heard();
	hsph_world_destroy(run->f->w); // refused: the step is still using the world
	run->destroy.calls = heard.calls;
	memcpy(run->destroy.function, heard.function, sizeof run->destroy.function);
}

static void call_from_field(const hsph_field_batch *batch, void *user)
{
	(void)batch;
	inside_run *run = user;
	if (!run->done++)
		call_all(run);
}

// A call refused with `code`, heard once by the handler under its own name, named in last_error.
static void check_refused(const inside_run *run, size_t k, const char *where)
{
	const outcome *o = &run->got[k];
	const char *name = run->e[k].name;
	ck_assert_msg(o->result == HSPH_ERROR_STATE, "%s %s gave %s", name, where, hsph_result_string(o->result));
	ck_assert_msg(o->calls == 1, "%s %s: the misuse handler was called %d times", name, where, o->calls);
	ck_assert_msg(strcmp(o->function, name) == 0, "%s %s: the handler heard of %s", name, where, o->function);
	ck_assert_msg(o->error_names_it, "%s %s: last_error does not name it", name, where);
}

static void check_allowed(const inside_run *run, size_t k, const char *where)
{
	const outcome *o = &run->got[k];
	ck_assert_msg(o->calls == 0 && o->result != HSPH_ERROR_STATE, "%s %s: %s, %d misuse calls (%s)", run->e[k].name,
	              where, hsph_result_string(o->result), o->calls, o->function);
}

// One step of the fixture's world with every entry called once from a pre-step callback
// (from_field = 0) or from the acceleration field, during the step (from_field = 1); then the world
// is back without the hook. What each call gave is in *run.
static void run_inside(fixture *f, inside_run *run, int from_field)
{
	memset(run, 0, sizeof *run);
	run->f = f;
	run->n = entries(&run->e);
	uint32_t handle = 0;
	if (from_field)
		ck_assert_int_eq(hsph_world_set_acceleration_field(f->w, call_from_field, run), HSPH_OK);
	else
		ck_assert_int_eq(hsph_world_add_step_callback(f->w, HSPH_STEP_PRE, call_from_callback, run, &handle), HSPH_OK);
	hsph_set_misuse_handler(on_misuse, &heard);
	test_step_ok(f->w, 1e-4);
	hsph_set_misuse_handler(NULL, NULL);
	ck_assert_int_eq(run->done, 1);
	if (from_field)
		ck_assert_int_eq(hsph_world_set_acceleration_field(f->w, NULL, NULL), HSPH_OK);
	else
		ck_assert_int_eq(hsph_world_remove_step_callback(f->w, handle), HSPH_OK);
}

// Inside a step callback the MUTABLE calls are refused and the rest work (callback-safe, or reads);
// during the step the OUTSIDE_STEP ones are refused too. Then the world steps on as before.
static void check_inside(int from_field)
{
	const char *where = from_field ? "during a step" : "inside a step callback";
	fixture f;
	fixture_make(&f);
	size_t particles = particle_count(f.w);
	static inside_run run;
	run_inside(&f, &run, from_field);
	for (size_t k = 0; k < run.n; ++k) {
		int kind = run.e[k].kind;
		if (kind == MUTABLE || (from_field && kind == OUTSIDE_STEP))
			check_refused(&run, k, where);
		else if (kind != THROUGH)
			check_allowed(&run, k, where);
	}
	if (!from_field) {
		ck_assert_int_eq(run.destroy.calls, 1);
		ck_assert_str_eq(run.destroy.function, "hsph_world_destroy");
	}
	check_usable(&f, particles);
	fixture_free(&f);
}

START_TEST(test_refused_inside_step_callback)
{
	check_inside(0);
}
END_TEST

START_TEST(test_refused_during_step)
{
	check_inside(1);
}
END_TEST

// During an asynchronous step (hsph_world_step_begin .. _step_end) every function is refused on the
// host's thread, reads included (the step is changing what they read), but the few the step allows;
// each refusal is heard once under its own name, and the last one is in last_error once the step has
// ended. Then the world steps on as before.
static const char *const async_allowed[] = {
	"hsph_world_step_end", "hsph_world_acquire_frame", "hsph_world_release_frame", "hsph_tool_get_feedback",
};
// Functions that return a value rather than a result (WRAP_VALUE, last_error): refused, they give the
// value of a NULL handle (last_error: a text that says why), which their wrapper does not map to STATE.
static const char *const value_functions[] = {
	"hsph_world_last_error", "hsph_world_time", "hsph_world_mesh_count", "hsph_world_mesh_at",
	"hsph_world_plugin_count", "hsph_world_emitter_at", "hsph_world_outlet_at", "hsph_world_suction_at",
};

static int listed(const char *name, const char *const *list, size_t n)
{
	for (size_t k = 0; k < n; ++k)
		if (strcmp(list[k], name) == 0)
			return 1;
	return 0;
}

START_TEST(test_refused_during_async_step)
{
	fixture f;
	fixture_make(&f);
	size_t particles = particle_count(f.w);
	const entry *e;
	size_t n = entries(&e);
	hsph_set_misuse_handler(on_misuse, &heard);
	ck_assert_int_eq(hsph_world_step_begin(f.w, 1e-4), HSPH_OK);
	const char *last = NULL;
	int refused = 0;
	for (size_t k = 0; k < n; ++k) {
		if (e[k].kind == THROUGH)
			continue; // reported by the getters they call
		reset_heard();
		hsph_result r = e[k].call(f.w, &f);
		if (listed(e[k].name, async_allowed, COUNT(async_allowed))) {
			if (strcmp(e[k].name, "hsph_world_step_end") == 0) {
				ck_assert_int_eq(r, HSPH_OK); // ends it: begin again for the rest
				ck_assert_int_eq(hsph_world_step_begin(f.w, 1e-4), HSPH_OK);
			}
			ck_assert_msg(heard.calls == 0 && r != HSPH_ERROR_STATE, "%s during an asynchronous step: %s, %d misuse calls",
			              e[k].name, hsph_result_string(r), heard.calls);
			continue;
		}
		ck_assert_msg(r == HSPH_ERROR_STATE || listed(e[k].name, value_functions, COUNT(value_functions)),
		              "%s during an asynchronous step gave %s", e[k].name, hsph_result_string(r));
		ck_assert_msg(heard.calls == 1, "%s during an asynchronous step: the misuse handler was called %d times",
		              e[k].name, heard.calls);
		ck_assert_msg(strcmp(heard.function, e[k].name) == 0, "%s during an asynchronous step: the handler heard of %s",
		              e[k].name, heard.function);
		last = e[k].name;
		++refused;
	}
	reset_heard();
	ck_assert_int_eq(hsph_world_step_end(f.w), HSPH_OK);
	ck_assert_int_eq(heard.calls, 0);
	hsph_set_misuse_handler(NULL, NULL);
	ck_assert_ptr_nonnull(last);
	ck_assert_msg(strstr(hsph_world_last_error(f.w), last) != NULL, "last_error \"%s\" does not name %s",
	              hsph_world_last_error(f.w), last);
	ck_assert_int_gt(refused, 50);
	check_usable(&f, particles);
	fixture_free(&f);
}
END_TEST

// ---------------------------------------------------------------------------------------------------
// Object ids (include/hemosph/id.h): for every kind, an id of another world, a zeroed id and an id past
// the count are refused with HSPH_ERROR_NOT_FOUND; a function that takes a non-const world records
// the one message of the hub ("FUNCTION: KIND id (INDEX, GENERATION) is not a KIND of this world").

static void expect_refused_id(const hsph_world *w, hsph_result r, const char *call, const char *function,
                              const char *kind)
{
	ck_assert_msg(r == HSPH_ERROR_NOT_FOUND, "%s gave %s", call, hsph_result_string(r));
	if (function == NULL)
		return; // a const getter: nothing recorded
	char prefix[96], tail[96];
	snprintf(prefix, sizeof prefix, "%s: %s id (", function, kind);
	snprintf(tail, sizeof tail, ") is not a %s of this world", kind);
	const char *e = hsph_world_last_error(w);
	ck_assert_msg(strncmp(e, prefix, strlen(prefix)) == 0 && strstr(e, tail) != NULL, "%s: last_error \"%s\"", call, e);
}

// The three ids of a kind no function may take, given the world's only object of that kind and the one
// of the other world.
#define BAD_IDS(type, own, other) { (other), { 0, 0 }, { (own).index + 1, (own).generation } }
#define REFUSED(w, call, function, kind) expect_refused_id((w), (call), #call, (function), (kind))

static hsph_result create_quiet(const hsph_plugin_api *api, hsph_world *world, const hsph_plugin_config *config,
                                void **out_user, char *error, size_t error_size)
{
	(void)api, (void)world, (void)config, (void)error, (void)error_size;
	*out_user = NULL;
	return HSPH_OK;
}

static const hsph_plugin_descriptor quiet_descriptor = {
	sizeof(hsph_plugin_descriptor), HSPH_PLUGIN_ABI_VERSION, "quiet", "1.0", create_quiet, NULL, NULL,
};

static const hsph_plugin_descriptor *quiet_plugin(const hsph_plugin_api *api)
{
	(void)api;
	return &quiet_descriptor;
}

START_TEST(test_foreign_zeroed_and_past_ids_are_refused)
{
	fixture a, b;
	fixture_make(&a);
	fixture_make(&b);
	hsph_world *w = a.w;
	ck_assert_uint_ne(a.mesh.generation, b.mesh.generation);
	// Every kind's ids carry the world's generation; the first object of each kind has index 1.
	ck_assert(a.tool.index == 1 && a.tool.generation == a.mesh.generation);
	ck_assert(a.emitter.index == 1 && a.emitter.generation == a.mesh.generation);
	ck_assert(a.outlet.index == 1 && a.outlet.generation == a.mesh.generation);
	ck_assert(a.suction.index == 1 && a.suction.generation == a.mesh.generation);
	ck_assert(a.host_surface.index == 1 && a.host_surface.generation == a.mesh.generation);
	ck_assert(hsph_world_emitter_at(w, 0).index == 1 && hsph_world_emitter_at(w, 0).generation == a.mesh.generation);
	ck_assert(hsph_world_outlet_at(w, 0).index == 1 && hsph_world_outlet_at(w, 1).index == 0);
	ck_assert(hsph_world_suction_at(w, 0).index == 1 && hsph_world_suction_at(w, 1).index == 0);
	hsph_plugin_id pa = { 0, 0 }, pb = { 0, 0 };
	ck_assert_int_eq(hsph_world_add_plugin(a.w, quiet_plugin, NULL, &pa), HSPH_OK);
	ck_assert_int_eq(hsph_world_add_plugin(b.w, quiet_plugin, NULL, &pb), HSPH_OK);
	ck_assert(pa.index == 1 && pa.generation == a.mesh.generation && pb.generation == b.mesh.generation);
	const char *name = NULL;
	ck_assert_int_eq(hsph_world_plugin_info(w, pa.index - 1, &name, NULL, NULL), HSPH_OK);
	ck_assert_str_eq(name, "quiet");

	const hsph_mesh_id meshes[3] = BAD_IDS(hsph_mesh_id, a.mesh, b.mesh);
	const hsph_tool_id tools[3] = BAD_IDS(hsph_tool_id, a.tool, b.tool);
	const hsph_emitter_id emitters[3] = BAD_IDS(hsph_emitter_id, a.emitter, b.emitter);
	const hsph_outlet_id outlets[3] = BAD_IDS(hsph_outlet_id, a.outlet, b.outlet);
	const hsph_suction_id suctions[3] = BAD_IDS(hsph_suction_id, a.suction, b.suction);
	const hsph_host_surface_id surfaces[3] = BAD_IDS(hsph_host_surface_id, a.host_surface, b.host_surface);
	for (int k = 0; k < 3; ++k) {
		hsph_mesh_stats ms;
		hsph_coupling_stats cs;
		hsph_tool_feedback tf;
		hsph_emitter_stats es;
		hsph_sink_stats ss;
		const float *forces;
		double area;
		REFUSED(w, hsph_mesh_set_parameters(w, meshes[k], &a.mesh_def), "hsph_mesh_set_parameters", "mesh");
		REFUSED(w, hsph_mesh_set_coupling(w, meshes[k], &a.coupling_def), "hsph_mesh_set_coupling", "mesh");
		REFUSED(w, hsph_mesh_get_stats(w, meshes[k], &ms, sizeof ms), NULL, "mesh");
		REFUSED(w, hsph_mesh_get_coupling_stats(w, meshes[k], &cs, sizeof cs), NULL, "mesh");
		REFUSED(w, hsph_mesh_wetted_area(w, meshes[k], 0.0f, &area, NULL), NULL, "mesh");
		REFUSED(w, hsph_tool_set_pose(w, tools[k], a.tool_def.position, NULL, NULL, NULL), "hsph_tool_set_pose", "tool");
		REFUSED(w, hsph_tool_get_feedback(w, tools[k], &tf, sizeof tf), NULL, "tool");
		REFUSED(w, hsph_emitter_set_rate(w, emitters[k], 0.0), "hsph_emitter_set_rate", "emitter");
		REFUSED(w, hsph_emitter_get_stats(w, emitters[k], &es, sizeof es), NULL, "emitter");
		REFUSED(w, hsph_outlet_get_stats(w, outlets[k], HSPH_ALL_PHASES, &ss, sizeof ss), NULL, "outlet");
		REFUSED(w, hsph_suction_set_active(w, suctions[k], 1), "hsph_suction_set_active", "suction tool");
		REFUSED(w, hsph_suction_set_pose(w, suctions[k], a.suction_def.position, NULL), "hsph_suction_set_pose",
		        "suction tool");
		REFUSED(w, hsph_suction_get_stats(w, suctions[k], HSPH_ALL_PHASES, &ss, sizeof ss), NULL, "suction tool");
		REFUSED(w, hsph_host_surface_update(w, surfaces[k], a.host_vertices, NULL), "hsph_host_surface_update",
		        "host surface");
		REFUSED(w, hsph_host_surface_forces(w, surfaces[k], &forces, NULL), NULL, "host surface");
	}
	// The world's own ids are taken, and the world is as usable as before.
	hsph_mesh_stats ms;
	hsph_tool_feedback tf;
	hsph_emitter_stats es;
	hsph_sink_stats ss;
	const float *forces;
	ck_assert_int_eq(hsph_mesh_get_stats(w, a.mesh, &ms, sizeof ms), HSPH_OK);
	ck_assert_int_eq(hsph_tool_get_feedback(w, a.tool, &tf, sizeof tf), HSPH_OK);
	ck_assert_int_eq(hsph_emitter_get_stats(w, a.emitter, &es, sizeof es), HSPH_OK);
	ck_assert_int_eq(hsph_outlet_get_stats(w, a.outlet, HSPH_ALL_PHASES, &ss, sizeof ss), HSPH_OK);
	ck_assert_int_eq(hsph_suction_get_stats(w, a.suction, HSPH_ALL_PHASES, &ss, sizeof ss), HSPH_OK);
	ck_assert_int_eq(hsph_host_surface_forces(w, a.host_surface, &forces, NULL), HSPH_OK);
	check_usable(&a, particle_count(w));
	fixture_free(&b);
	fixture_free(&a);
}
END_TEST

// Every exported function (tests/abi/symbols.txt, make abi-baseline) is driven above, pending, or
// takes no world.
START_TEST(test_every_public_function_is_covered)
{
	const char *path = getenv("HSPH_ABI_SYMBOLS");
	FILE *in = fopen(path && *path ? path : "tests/abi/symbols.txt", "r");
	ck_assert_msg(in != NULL, "cannot open tests/abi/symbols.txt (run from the repository root or set HSPH_ABI_SYMBOLS)");
	char line[256];
	int symbols = 0;
	while (fgets(line, sizeof line, in)) {
		char name[128], type[8];
		if (sscanf(line, "%127s %7s", name, type) != 2 || strcmp(type, "T") != 0)
			continue;
		++symbols;
		int found = 0;
		for (size_t k = 0; !found && k < COUNT(guarded); ++k)
			found = strcmp(guarded[k].name, name) == 0;
		for (size_t k = 0; !found && k < COUNT(no_world); ++k)
			found = strcmp(no_world[k], name) == 0;
		ck_assert_msg(found, "%s is exported but neither driven by tests/test_guards.c nor listed as taking no world",
		              name);
	}
	fclose(in);
	ck_assert_int_eq(symbols, (int)(COUNT(guarded) + COUNT(no_world)));
}
END_TEST


// An id outlives its world: a world made after it, often at the freed address, refuses it (the
// generation counts the worlds made, not only their addresses).
START_TEST(test_id_of_a_destroyed_world_is_refused)
{
	fixture a, b;
	fixture_make(&a);
	hsph_emitter_id old = a.emitter;
	hsph_tool_id old_tool = a.tool;
	fixture_free(&a);
	fixture_make(&b);
	ck_assert_uint_ne(old.generation, b.emitter.generation);
	hsph_emitter_stats es;
	ck_assert_int_eq(hsph_emitter_get_stats(b.w, old, &es, sizeof es), HSPH_ERROR_NOT_FOUND);
	hsph_tool_feedback tf;
	ck_assert_int_eq(hsph_tool_get_feedback(b.w, old_tool, &tf, sizeof tf), HSPH_ERROR_NOT_FOUND);
	fixture_free(&b);
}
END_TEST

Suite *guards_suite(void)
{
	Suite *s = suite_create("guards");
	TCase *tc = tcase_create("guards");
	tcase_set_timeout(tc, 60);
	tcase_add_test(tc, test_null_handle_is_misuse);
	tcase_add_test(tc, test_refused_inside_step_callback);
	tcase_add_test(tc, test_refused_during_step);
	tcase_add_test(tc, test_refused_during_async_step);
	tcase_add_test(tc, test_every_public_function_is_covered);
	tcase_add_test(tc, test_foreign_zeroed_and_past_ids_are_refused);
	tcase_add_test(tc, test_id_of_a_destroyed_world_is_refused);
	suite_add_tcase(s, tc);
	return s;
}
