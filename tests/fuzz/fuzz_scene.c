// Scene files (src/io/scene_*.c): hsph_scene_parse() on the input as a whole file, every getter on what
// it accepted, then hsph_scene_create_world() on it.
//
// The cost of a world is capped two ways, both documented in tests/fuzz/README.md:
// - hsph_scene_create_world_limited() with max_particles = FUZZ_MAX_PARTICLES, small per-mesh caps and
//   no plugins (what a host loading an untrusted scene does), so a block of 10^12 particles or a mesh
//   of millions of tetrahedra is refused by the library's own limits, and a [plugin] section is
//   refused with its file and line instead of dlopen()ing whatever path the input names
//   (fuzz_plugin.c covers the plugin set-up);
// - the capped allocator of fuzz_common.c makes a huge grid fail as out of memory.
// The scene is named SCRATCH/scene.ini, where a small TetGen mesh m.node / m.ele is written, so that
// `file = m` builds a mesh from a file; any other mesh path reads only files named *.node and *.ele,
// of which a system has none. The fuzz build has no OpenMP, so `threads` does not matter.
#include <stdio.h>
#include <string.h>

#include "fuzz_common.h"
#include "hemosph/hemosph.h"
#include "hemosph/scene.h"

#define FUZZ_MAX_PARTICLES 20000u
// A generated tube or box of a few thousand tetrahedra is fine; millions are refused.
#define FUZZ_MAX_MESH_NODES 20000u
#define FUZZ_MAX_MESH_TETS 60000u

// Two tetrahedra inside the seeds' domains, fixed by a box around the origin corner.
static const char mesh_node[] = "5 3 0 0\n0 0.06 0.06 0.06\n1 0.09 0.06 0.06\n2 0.06 0.09 0.06\n3 0.06 0.06 0.09\n"
                                "4 0.09 0.09 0.09\n";
static const char mesh_ele[] = "2 4 0\n0 0 1 2 3\n1 1 2 3 4\n";

static int one_pass(const uint8_t *data, size_t size)
{
	static char scene_name[512], prefix[520];
	if (scene_name[0] == '\0') {
		char path[512];
		fuzz_write_file(fuzz_path("m.node", path, sizeof path), mesh_node, sizeof mesh_node - 1);
		fuzz_write_file(fuzz_path("m.ele", path, sizeof path), mesh_ele, sizeof mesh_ele - 1);
		fuzz_path("scene.ini", scene_name, sizeof scene_name);
		snprintf(prefix, sizeof prefix, "%s:", scene_name);
	}
	hsph_scene *scene = (hsph_scene *)1;
	char error[1024];
	hsph_result r = hsph_scene_parse((const char *)data, size, scene_name, &scene, error, sizeof error);
	if (r != HSPH_OK) {
		if (scene != NULL)
			fuzz_fail("hsph_scene_parse", "failed but left a scene");
		fuzz_expect_message(error, prefix, "hsph_scene_parse");
		fuzz_expect_position(error, prefix, fuzz_line_count(data, size), "hsph_scene_parse");
		fuzz_debug("parse", error);
		return 0;
	}
	if (scene == NULL)
		fuzz_fail("hsph_scene_parse", "succeeded without a scene");

	hsph_run_settings run;
	hsph_render_settings render;
	if (hsph_scene_get_run_settings(scene, &run, sizeof run) != HSPH_OK ||
	    hsph_scene_get_render_settings(scene, &render, sizeof render) != HSPH_OK)
		fuzz_fail("hsph_scene_get_*_settings", "failed on a parsed scene");
	for (size_t i = 0; i < hsph_scene_block_count(scene); ++i) {
		hsph_block_def block;
		const char *name = NULL;
		if (hsph_scene_get_block(scene, i, &block, sizeof block, &name) != HSPH_OK || name == NULL)
			fuzz_fail("hsph_scene_get_block", "failed on a parsed scene");
	}
	(void)hsph_scene_mesh_count(scene);

	{
		hsph_scene_limits limits;
		hsph_scene_limits_init(&limits, sizeof limits);
		limits.max_particles = FUZZ_MAX_PARTICLES;
		limits.max_mesh_nodes = FUZZ_MAX_MESH_NODES;
		limits.max_mesh_tets = FUZZ_MAX_MESH_TETS;
		limits.allow_plugins = 0;
		hsph_world *world = (hsph_world *)1;
		r = hsph_scene_create_world_limited(scene, &limits, &world, error, sizeof error);
		if (r == HSPH_OK) {
			if (world == NULL)
				fuzz_fail("hsph_scene_create_world", "succeeded without a world");
			hsph_world_info info;
			if (hsph_world_get_info(world, &info, sizeof info) != HSPH_OK)
				fuzz_fail("hsph_world_get_info", hsph_world_last_error(world));
			fuzz_debug("created", "");
			hsph_world_destroy(world);
		} else {
			if (world != NULL)
				fuzz_fail("hsph_scene_create_world", "failed but left a world");
			fuzz_expect_message(error, prefix, "hsph_scene_create_world");
			fuzz_expect_position(error, prefix, fuzz_line_count(data, size), "hsph_scene_create_world");
			fuzz_debug("create", error);
		}
	}
	hsph_scene_destroy(scene);
	return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	return fuzz_run(data, size, one_pass);
}
