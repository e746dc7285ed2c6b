// Writes the generated part of the seed corpus (make fuzz-seeds): particle dumps written by
// hsph_vtk_write_particles() (a small block at rest, the same after a few steps, an empty world), a
// mesh dump the particle reader must refuse (UNSTRUCTURED_GRID), and TetGen files of a generated box
// in the fuzz_tetgen.c input layout. The hand-written seeds sit beside them in tests/fuzz/corpus/.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/hemosph.h"
#include "hemosph/io.h"
#include "hemosph/mesh.h"

static void check(hsph_result r, const char *what, const char *error)
{
	if (r != HSPH_OK) {
		fprintf(stderr, "gen_seeds: %s: %s\n", what, error);
		exit(1);
	}
}

static hsph_world *small_world(float size)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = 0.01f;
	def.num_threads = 1;
	for (int a = 0; a < 3; ++a)
		def.domain_max[a] = 0.1f;
	hsph_world *world = NULL;
	char error[256];
	check(hsph_world_create(&def, &world, error, sizeof error), "hsph_world_create", error);
	if (size > 0.0f) {
		hsph_block_def block;
		hsph_block_def_init(&block, sizeof block);
		for (int a = 0; a < 3; ++a) {
			block.min[a] = 0.02f;
			block.max[a] = 0.02f + size;
		}
		check(hsph_world_add_block(world, &block, NULL), "hsph_world_add_block", hsph_world_last_error(world));
	}
	return world;
}

static void write_tetgen(const char *path, const hsph_mesh_data *m)
{
	FILE *f = fopen(path, "wb");
	if (f == NULL) {
		perror(path);
		exit(1);
	}
	fprintf(f, "# box from hsph_mesh_generate_box\n%zu 3 0 0\n", m->node_count);
	for (size_t i = 0; i < m->node_count; ++i)
		fprintf(f, "%zu %.9g %.9g %.9g\n", i, m->nodes[3 * i], m->nodes[3 * i + 1], m->nodes[3 * i + 2]);
	fprintf(f, "----\n%zu 4 0\n", m->tet_count);
	for (size_t t = 0; t < m->tet_count; ++t)
		fprintf(f, "%zu %u %u %u %u\n", t, m->tets[4 * t], m->tets[4 * t + 1], m->tets[4 * t + 2], m->tets[4 * t + 3]);
	fclose(f);
}

int main(int argc, char **argv)
{
	const char *dir = argc > 1 ? argv[1] : "tests/fuzz/corpus";
	char path[512], error[256];

	hsph_world *w = small_world(0.02f); // 2 x 2 x 2 lattice cells: a few dozen particles
	snprintf(path, sizeof path, "%s/vtk/block_rest.vtk", dir);
	check(hsph_vtk_write_particles(w, path, error, sizeof error), "hsph_vtk_write_particles", error);
	check(hsph_world_advance(w, 0.002, 100, NULL), "hsph_world_advance", hsph_world_last_error(w));
	snprintf(path, sizeof path, "%s/vtk/block_moving.vtk", dir);
	check(hsph_vtk_write_particles(w, path, error, sizeof error), "hsph_vtk_write_particles", error);
	snprintf(path, sizeof path, "%s/vtk/block_moving.vtp", dir);
	check(hsph_vtp_write_particles(w, path, error, sizeof error), "hsph_vtp_write_particles", error);

	hsph_box_mesh_params box;
	memset(&box, 0, sizeof box);
	for (int a = 0; a < 3; ++a) {
		box.min[a] = 0.06f;
		box.max[a] = 0.09f;
		box.cells[a] = a == 0 ? 2 : 1;
	}
	hsph_mesh_data data;
	check(hsph_mesh_generate_box(&box, &data, error, sizeof error), "hsph_mesh_generate_box", error);
	snprintf(path, sizeof path, "%s/tetgen/box_2x1x1", dir);
	write_tetgen(path, &data);
	hsph_mesh_def mdef;
	hsph_mesh_def_init(&mdef, sizeof mdef);
	mdef.node_count = data.node_count;
	mdef.nodes = data.nodes;
	mdef.tet_count = data.tet_count;
	mdef.tets = data.tets;
	hsph_mesh_id id;
	check(hsph_world_add_mesh(w, &mdef, &id), "hsph_world_add_mesh", hsph_world_last_error(w));
	snprintf(path, sizeof path, "%s/vtk/mesh_unstructured.vtk", dir);
	check(hsph_vtk_write_mesh(w, id, path, error, sizeof error), "hsph_vtk_write_mesh", error);
	hsph_mesh_data_free(&data);
	hsph_world_destroy(w);

	w = small_world(0.0f);
	snprintf(path, sizeof path, "%s/vtk/empty.vtk", dir);
	check(hsph_vtk_write_particles(w, path, error, sizeof error), "hsph_vtk_write_particles", error);
	snprintf(path, sizeof path, "%s/vtk/empty.vtp", dir);
	check(hsph_vtp_write_particles(w, path, error, sizeof error), "hsph_vtp_write_particles", error);
	hsph_world_destroy(w);
	return 0;
}
