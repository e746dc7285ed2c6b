// TetGen reader (src/mesh_tetgen.c): the input is BASE.node, a line "----", then BASE.ele; without
// the separator line the whole input is BASE.node and BASE.ele does not exist. Both files are
// written to the scratch directory and read back with hsph_mesh_read_tetgen(); a mesh it accepts is
// then handed to hsph_world_add_mesh() of a default world, whose checks (degenerate, inverted and
// overlapping tetrahedra) see the reader's output just as a scene's [mesh NAME] would.
#include <stdio.h>
#include <string.h>

#include "fuzz_common.h"
#include "hemosph/hemosph.h"
#include "hemosph/mesh.h"

static const char separator[] = "\n----\n";

static int one_pass(const uint8_t *data, size_t size)
{
	size_t n = sizeof separator - 1, split = size;
	for (size_t i = 0; i + n <= size; ++i)
		if (memcmp(data + i, separator, n) == 0) {
			split = i;
			break;
		}
	char base[512], node[600], ele[600];
	fuzz_path("mesh", base, sizeof base);
	snprintf(node, sizeof node, "%s.node", base);
	snprintf(ele, sizeof ele, "%s.ele", base);
	if (split < size) {
		fuzz_write_file(node, data, split + 1); // keeps the line ending of the last .node line
		fuzz_write_file(ele, data + split + n, size - split - n);
	} else {
		fuzz_write_file(node, data, size);
		remove(ele);
	}

	hsph_mesh_data mesh;
	char error[1024];
	hsph_result r = hsph_mesh_read_tetgen(base, &mesh, error, sizeof error);
	if (r != HSPH_OK) {
		if (mesh.nodes != NULL || mesh.tets != NULL || mesh.node_count || mesh.tet_count)
			fuzz_fail("hsph_mesh_read_tetgen", "failed but left data");
		fuzz_expect_message(error, base, "hsph_mesh_read_tetgen");
		char prefix[620];
		snprintf(prefix, sizeof prefix, "%s:", node);
		fuzz_expect_position(error, prefix, fuzz_line_count(data, split < size ? split + 1 : size), "hsph_mesh_read_tetgen");
		if (split < size) {
			snprintf(prefix, sizeof prefix, "%s:", ele);
			fuzz_expect_position(error, prefix, fuzz_line_count(data + split + n, size - split - n),
			                     "hsph_mesh_read_tetgen");
		}
		fuzz_debug("read", error);
		return 0;
	}
	if (mesh.nodes == NULL || mesh.tets == NULL || mesh.node_count < 4 || mesh.tet_count < 1)
		fuzz_fail("hsph_mesh_read_tetgen", "succeeded with an empty mesh");
	for (size_t t = 0; t < 4 * mesh.tet_count; ++t)
		if (mesh.tets[t] >= mesh.node_count)
			fuzz_fail("hsph_mesh_read_tetgen", "node index out of range");

	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.num_threads = 1;
	hsph_world *world = NULL;
	if (hsph_world_create(&def, &world, error, sizeof error) != HSPH_OK) {
		if (!fuzz_injecting())
			fuzz_fail("hsph_world_create", error);
		hsph_mesh_data_free(&mesh);
		return 0;
	}
	hsph_mesh_def mdef;
	hsph_mesh_def_init(&mdef, sizeof mdef);
	mdef.name = "fuzz";
	mdef.node_count = mesh.node_count;
	mdef.nodes = mesh.nodes;
	mdef.tet_count = mesh.tet_count;
	mdef.tets = mesh.tets;
	hsph_mesh_id id;
	if (hsph_world_add_mesh(world, &mdef, &id) != HSPH_OK) {
		fuzz_expect_message(hsph_world_last_error(world), NULL, "hsph_world_add_mesh");
		fuzz_debug("add_mesh", hsph_world_last_error(world));
	} else {
		fuzz_debug("mesh added", "");
	}
	hsph_world_destroy(world);
	hsph_mesh_data_free(&mesh);
	return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	return fuzz_run(data, size, one_pass);
}
