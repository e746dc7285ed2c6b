// VTK particle dumps (src/io/io_vtk_read.c, src/io/io_vtk_xml_read.c): the input is written to a file in the
// scratch directory and read with hsph_read_particles(), which hands legacy files ("# vtk" first) to
// hsph_vtk_read_particles() and anything else to the XML reader hsph_vtp_read_particles(). A dump it accepts must have every array (zeros or 0..count-1
// where the file had none), each readable over `count` elements (ASan sees an overrun). A small
// dump is then put into a world with hsph_world_add_particles() (which must refuse non-finite or
// outside positions with a message), and what the world accepted is written with
// hsph_vtk_write_particles() and read again: positions and velocities must come back bit for bit.
// The input is also read as a tissue mesh (hsph_vtk_read_mesh: the same parser).
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"
#include "hemosph/hemosph.h"
#include "hemosph/io.h"
#include "hemosph/mesh.h"

#define ROUND_TRIP_MAX 4096

static void round_trip(const hsph_particle_dump *dump)
{
	size_t n = dump->count;
	float *pos = malloc(3 * n * sizeof *pos), *vel = malloc(3 * n * sizeof *vel);
	uint32_t *ids = malloc(n * sizeof *ids);
	if (pos == NULL || vel == NULL || ids == NULL)
		fuzz_fail("round trip", "out of memory");
	for (size_t i = 0; i < n; ++i) {
		pos[3 * i] = dump->x[i], pos[3 * i + 1] = dump->y[i], pos[3 * i + 2] = dump->z[i];
		vel[3 * i] = dump->vx[i], vel[3 * i + 1] = dump->vy[i], vel[3 * i + 2] = dump->vz[i];
	}
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.num_threads = 1;
	hsph_world *world = NULL;
	char error[1024];
	if (hsph_world_create(&def, &world, error, sizeof error) != HSPH_OK) {
		if (!fuzz_injecting())
			fuzz_fail("hsph_world_create", error);
	} else if (hsph_world_add_particles(world, n, pos, vel, ids) != HSPH_OK) {
		fuzz_expect_message(hsph_world_last_error(world), NULL, "hsph_world_add_particles");
		fuzz_debug("add_particles", hsph_world_last_error(world));
	} else {
		fuzz_debug("round trip", "");
		char path[512];
		fuzz_path("round.vtk", path, sizeof path);
		hsph_particle_dump back;
		memset(&back, 0, sizeof back);
		if (hsph_vtk_write_particles(world, path, error, sizeof error) != HSPH_OK) {
			if (!fuzz_injecting())
				fuzz_fail("hsph_vtk_write_particles", error);
			fuzz_expect_message(error, path, "hsph_vtk_write_particles");
		} else if (hsph_vtk_read_particles(path, &back, error, sizeof error) != HSPH_OK) {
			if (!fuzz_injecting())
				fuzz_fail("hsph_vtk_read_particles of hsph_vtk_write_particles", error);
			fuzz_expect_message(error, path, "hsph_vtk_read_particles");
		} else if (back.count != n) {
			fuzz_fail("round trip", "particle count changed");
		}
		// The world may reorder its particles; the ids say which input each one was.
		for (size_t k = 0; k < back.count; ++k) {
			size_t i = 0;
			while (i < n && ids[i] != back.id[k])
				++i;
			if (i == n)
				fuzz_fail("round trip", "an id that was never handed out");
			const float got[6] = { back.x[k], back.y[k], back.z[k], back.vx[k], back.vy[k], back.vz[k] };
			const float want[6] = { pos[3 * i], pos[3 * i + 1], pos[3 * i + 2], vel[3 * i], vel[3 * i + 1], vel[3 * i + 2] };
			if (memcmp(got, want, sizeof got) != 0)
				fuzz_fail("round trip", "a position or velocity changed");
		}
		hsph_particle_dump_free(&back);
		remove(path);
	}
	hsph_world_destroy(world);
	free(pos);
	free(vel);
	free(ids);
}

// The same bytes as a tissue mesh (hsph_vtk_read_mesh, the same parser with UNSTRUCTURED_GRID's
// cells): a failure leaves nothing and names the file and a position in it; a mesh it accepts has
// every node index below the node count, and a boundary (hsph_mesh_boundary) that fits 4 per tet.
static void mesh_pass(const char *path, size_t size)
{
	hsph_mesh_data mesh;
	char error[1024];
	double time = 0.0;
	if (hsph_vtk_read_mesh(path, &mesh, &time, error, sizeof error) != HSPH_OK) {
		if (mesh.node_count != 0 || mesh.nodes != NULL || mesh.tets != NULL)
			fuzz_fail("hsph_vtk_read_mesh", "failed but left data");
		fuzz_expect_message(error, path, "hsph_vtk_read_mesh");
		char prefix[520];
		snprintf(prefix, sizeof prefix, "%s:", path);
		fuzz_expect_position(error, prefix, size, "hsph_vtk_read_mesh");
		return;
	}
	double sum = 0.0;
	for (size_t i = 0; i < 3 * mesh.node_count; ++i)
		sum += mesh.nodes[i] == mesh.nodes[i] ? 0.0 : 1.0; // touch every element
	for (size_t k = 0; k < 4 * mesh.tet_count; ++k)
		if (mesh.tets[k] >= mesh.node_count)
			fuzz_fail("hsph_vtk_read_mesh", "a node index past the nodes");
	(void)sum;
	uint32_t *tri = malloc((12 * mesh.tet_count + 1) * sizeof *tri);
	size_t count = 0;
	if (tri == NULL)
		fuzz_fail("mesh boundary", "out of memory");
	if (hsph_mesh_boundary(&mesh, tri, &count, error, sizeof error) == HSPH_OK && count > 4 * mesh.tet_count)
		fuzz_fail("hsph_mesh_boundary", "more triangles than 4 per tet");
	free(tri);
	hsph_mesh_data_free(&mesh);
}

static int one_pass(const uint8_t *data, size_t size)
{
	char path[512];
	fuzz_path("dump.vtk", path, sizeof path);
	fuzz_write_file(path, data, size);
	mesh_pass(path, size);

	hsph_particle_dump dump;
	char error[1024];
	hsph_result r = hsph_read_particles(path, &dump, error, sizeof error);
	if (r != HSPH_OK) {
		if (dump.count != 0 || dump.x != NULL || dump.id != NULL)
			fuzz_fail("hsph_read_particles", "failed but left data");
		fuzz_expect_message(error, path, "hsph_read_particles");
		char prefix[520];
		snprintf(prefix, sizeof prefix, "%s:", path);
		fuzz_expect_position(error, prefix, size, "hsph_read_particles");
		fuzz_debug("read", error);
		return 0;
	}
	float *arrays[8] = { dump.x, dump.y, dump.z, dump.vx, dump.vy, dump.vz, dump.density, dump.pressure };
	if (dump.id == NULL)
		fuzz_fail("hsph_vtk_read_particles", "no id array");
	double sum = isfinite(dump.time) ? 0.0 : 1.0;
	for (int a = 0; a < 8; ++a) {
		if (arrays[a] == NULL)
			fuzz_fail("hsph_vtk_read_particles", "an array is missing");
		for (size_t i = 0; i < dump.count; ++i)
			sum += arrays[a][i] == arrays[a][i] ? 0.0 : 1.0; // touch every element
	}
	for (size_t i = 0; i < dump.count; ++i)
		sum += dump.id[i] == 0 ? 1.0 : 0.0;
	(void)sum;
	if (dump.count > 0 && dump.count <= ROUND_TRIP_MAX)
		round_trip(&dump);
	hsph_particle_dump_free(&dump);
	if (dump.x != NULL || dump.count != 0)
		fuzz_fail("hsph_particle_dump_free", "left data");
	return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	return fuzz_run(data, size, one_pass);
}
