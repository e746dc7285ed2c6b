// Periodic domain axes (hsph_world_def.periodic_axes; src/fluid/walls.h: a seam is an image
// translated by the box's length): the lists see across the seam at the minimum-image distance, the
// density equals that of an unwrapped copy of the fluid, a particle moving through the seam is
// wrapped, a resting lattice in a fully periodic box stays at rest at its rest density, momentum is
// conserved across the seams, 1 and 2 threads give the same bits, and the scene key and the refusals.
#include <check.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "suites.h"
#include "test_util.h"
#include "hemosph/mesh.h"
#include "fluid/neighbours.h"
#include "fluid/walls.h"
#include "world/world.h"

static double next_uniform(uint64_t *state)
{
	*state ^= *state << 13;
	*state ^= *state >> 7;
	*state ^= *state << 17;
	return (double)(*state >> 11) / 9007199254740992.0;
}

#define DX 1e-3f

// A world of n[a] lattice cells of DX on each axis, periodic on `axes`, no gravity and no surface
// tension (a fully periodic box has no surface).
static hsph_world *make_world(unsigned axes, const int n[3], int threads, int solver)
{
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.spacing = DX;
	def.gravity[1] = 0.0f;
	def.surface_tension = 0.0f;
	def.num_threads = threads;
	def.solver = solver;
	def.periodic_axes = axes;
	for (int a = 0; a < 3; ++a) {
		def.domain_min[a] = 0.0f;
		def.domain_max[a] = (float)n[a] * DX;
	}
	hsph_world *w = NULL;
	char error[512];
	ck_assert_msg(hsph_world_create(&def, &w, error, sizeof error) == HSPH_OK, "%s", error);
	return w;
}

// The lattice sites (i + 1/2) DX of the n cells, each moved by up to `jitter` DX on every axis;
// returns the count (3 floats each in pos).
static size_t lattice(const int n[3], double jitter, uint64_t seed, float *pos)
{
	size_t k = 0;
	for (int z = 0; z < n[2]; ++z)
		for (int y = 0; y < n[1]; ++y)
			for (int x = 0; x < n[0]; ++x, ++k) {
				const int c[3] = { x, y, z };
				for (int a = 0; a < 3; ++a)
					pos[3 * k + a] = (float)(((double)c[a] + 0.5 + jitter * (2.0 * next_uniform(&seed) - 1.0)) * DX);
			}
	return k;
}

static void add(hsph_world *w, size_t count, const float *pos, const float *vel)
{
	ck_assert_msg(hsph_world_add_particles(w, count, pos, vel, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
}

// The lists of a periodic world against brute force: every pair whose minimum-image distance (on the
// periodic axes) is below the reach is in i's list, as a fluid entry or a seam image (an image code
// that reflects nothing), and no entry of those lies beyond it. Pairs within 1e-5 of the reach are
// left out of the comparison (float rounding of the two ways of measuring them).
START_TEST(test_lists_see_across_the_seam)
{
	const int n[3] = { 10, 7, 9 };
	hsph_world *w = make_world(HSPH_PERIODIC_X | HSPH_PERIODIC_Z, n, 1, HSPH_SOLVER_WCSPH);
	float *pos = malloc(3 * 630 * sizeof *pos);
	size_t count = lattice(n, 0.45, 99, pos);
	add(w, count, pos, NULL);
	free(pos);
	ck_assert_int_eq(hsph__neighbours_build(w), HSPH_OK);
	const particle_store *ps = &w->particles;
	const wall_box *wb = &w->sph.walls;
	const double reach = w->sph.h * (1.0 + w->skin);
	size_t seam_pairs = 0;
	for (size_t i = 0; i < ps->count; ++i) {
		const uint32_t *list = w->nbr_buffers[0].data + ps->nbr_offset[i];
		const uint32_t fluid = ps->nbr_count[i], images = ps->nbr_images[i];
		const wall_frame frame = wall_frame_of(wb, ps->wall_sides[i]);
		uint8_t *seen = calloc(ps->count, 1);
		const float pi[3] = { ps->x[i], ps->y[i], ps->z[i] };
		for (uint32_t e = 0; e < fluid + images; ++e) {
			const uint32_t j = list[e] & WALL_INDEX_MASK, code = e < fluid ? 0u : list[e] >> WALL_IMAGE_SHIFT;
			if (wall_mirrored(&frame, code))
				continue; // a wall's image (y), not a neighbour
			const float pj[3] = { ps->x[j], ps->y[j], ps->z[j] };
			float g[3];
			wall_image(&frame, code, pj, g);
			const double r = sqrt(pow(pi[0] - g[0], 2) + pow(pi[1] - g[1], 2) + pow(pi[2] - g[2], 2));
			ck_assert_msg(!seen[j], "particle %zu sees %u twice", i, j);
			seen[j] = 1;
			ck_assert_msg(r < reach * (1.0 + 1e-5), "entry %u of %zu at %g, beyond the reach %g", j, i, r, reach);
			seam_pairs += code != 0;
		}
		for (size_t j = 0; j < ps->count; ++j) {
			if (j == i)
				continue;
			double r2 = 0.0;
			const float pj[3] = { ps->x[j], ps->y[j], ps->z[j] };
			for (int a = 0; a < 3; ++a) {
				double d = (double)pi[a] - pj[a];
				if (wb->periodic >> a & 1u)
					d -= wb->length[a] * floor(d / wb->length[a] + 0.5);
				r2 += d * d;
			}
			if (sqrt(r2) < reach * (1.0 - 1e-5))
				ck_assert_msg(seen[j], "particle %zu misses %zu at minimum-image distance %g < %g", i, j, sqrt(r2), reach);
		}
		free(seen);
	}
	ck_assert_msg(seam_pairs > 1000, "only %zu pairs across the seams", seam_pairs);
	hsph_world_destroy(w);
}
END_TEST

// The density of a jittered fluid periodic along x equals that of its unwrapped copy: the same
// particles with a copy shifted by -L and +L on each side in a box with walls far beyond them.
// Tolerance 1e-5 of rho0: the same ~40 float terms summed in another order (fluid entries vs images).
START_TEST(test_density_equals_unwrapped_copy)
{
	const int n[3] = { 8, 6, 6 };
	const size_t count = 8 * 6 * 6;
	hsph_world *w = make_world(HSPH_PERIODIC_X, n, 1, HSPH_SOLVER_WCSPH);
	float *pos = malloc(9 * count * sizeof *pos);
	lattice(n, 0.3, 7, pos);
	add(w, count, pos, NULL);
	const float length = 8 * DX, h = w->sph.h;
	const float min[3] = { -length - 3.0f * h, 0.0f, 0.0f }, max[3] = { 2.0f * length + 3.0f * h, 6 * DX, 6 * DX };
	hsph_world_def def = w->def;
	def.periodic_axes = 0;
	for (int a = 0; a < 3; ++a)
		def.domain_min[a] = min[a], def.domain_max[a] = max[a];
	hsph_world *u = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &u, NULL, 0), HSPH_OK);
	add(u, count, pos, NULL); // the middle copy first: ids as in w
	for (size_t i = 0; i < count; ++i) {
		memcpy(pos + 3 * count + 3 * i, pos + 3 * i, 3 * sizeof *pos);
		memcpy(pos + 6 * count + 3 * i, pos + 3 * i, 3 * sizeof *pos);
		pos[3 * count + 3 * i] -= length;
		pos[6 * count + 3 * i] += length;
	}
	add(u, 2 * count, pos + 3 * count, NULL);
	free(pos);
	test_step_ok(w, 1e-6);
	test_step_ok(u, 1e-6);
	hsph_particle_view vw, vu;
	hsph_world_get_particles(w, &vw, sizeof vw);
	hsph_world_get_particles(u, &vu, sizeof vu);
	float *by_id = calloc(3 * count, sizeof *by_id);
	for (size_t i = 0; i < vu.count; ++i)
		if (vu.id[i] < count)
			by_id[vu.id[i]] = vu.density[i];
	double worst = 0.0, lowest = 1e30, highest = 0.0;
	for (size_t i = 0; i < vw.count; ++i) {
		ck_assert_uint_lt(vw.id[i], count);
		double e = fabs((double)vw.density[i] - by_id[vw.id[i]]) / w->def.rest_density;
		worst = e > worst ? e : worst;
		lowest = vw.density[i] < lowest ? vw.density[i] : lowest;
		highest = vw.density[i] > highest ? vw.density[i] : highest;
	}
	printf("periodic density vs unwrapped copy: worst %.3g of rho0 (density %.1f .. %.1f kg/m^3)\n", worst, lowest, highest);
	ck_assert_msg(worst <= 1e-5, "density differs from the unwrapped copy's by %g of rho0", worst);
	ck_assert_msg(highest - lowest > 1.0, "the jitter gave no density spread to compare");
	free(by_id);
	hsph_world_destroy(w);
	hsph_world_destroy(u);
}
END_TEST

// A fluid in uniform motion along a periodic x through the seam: an exact solution (no gradient of
// anything). After 1.5 box lengths every position lies within the list skin (0.1 h) of the box, is
// wrapped into it by hsph_world_wrap_points, and each particle is where x0 + U t wrapped puts it
// (within 1e-6 m, 1e-3 DX: float rounding over ~300 steps); speed and density unchanged (1e-4).
static void check_moving_through(int solver)
{
	const int n[3] = { 8, 6, 6 };
	const size_t count = 8 * 6 * 6;
	hsph_world *w = make_world(HSPH_PERIODIC_X | HSPH_PERIODIC_Y | HSPH_PERIODIC_Z, n, 1, solver);
	float *pos = malloc(3 * count * sizeof *pos), *vel = malloc(3 * count * sizeof *vel);
	lattice(n, 0.0, 1, pos);
	const float speed = 0.5f;
	for (size_t i = 0; i < count; ++i)
		vel[3 * i] = speed, vel[3 * i + 1] = vel[3 * i + 2] = 0.0f;
	add(w, count, pos, vel);
	const double length = 8 * DX, end = 1.5 * length / speed;
	uint32_t steps = 0;
	ck_assert_msg(hsph_world_advance(w, end, 100000, &steps) == HSPH_OK, "%s", hsph_world_last_error(w));
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	float *p = malloc(3 * v.count * sizeof *p);
	const double slack = 0.1 * w->sph.h * 1.001;
	double worst_x = 0.0, worst_v = 0.0, worst_rho = 0.0;
	for (size_t i = 0; i < v.count; ++i) {
		ck_assert_msg(v.x[i] >= -slack && v.x[i] <= length + slack, "particle %u at x = %g m, outside the box and its skin",
		              v.id[i], v.x[i]);
		p[3 * i] = v.x[i], p[3 * i + 1] = v.y[i], p[3 * i + 2] = v.z[i];
	}
	ck_assert_int_eq(hsph_world_wrap_points(w, p, v.count), HSPH_OK);
	const double t = hsph_world_time(w);
	for (size_t i = 0; i < v.count; ++i) {
		ck_assert_msg(p[3 * i] >= 0.0f && p[3 * i] < (float)length, "wrapped x = %.9g m outside [0, %g)", p[3 * i], length);
		ck_assert(p[3 * i + 1] == v.y[i] && p[3 * i + 2] == v.z[i]);
		double expect = pos[3 * v.id[i]] + speed * t;
		expect -= length * floor(expect / length);
		double d = fabs(p[3 * i] - expect);
		d = d > length / 2 ? length - d : d;
		worst_x = d > worst_x ? d : worst_x;
		double dv = fabs(sqrt((double)v.vx[i] * v.vx[i] + (double)v.vy[i] * v.vy[i] + (double)v.vz[i] * v.vz[i]) - speed) / speed;
		worst_v = dv > worst_v ? dv : worst_v;
		double dr = fabs(v.density[i] / w->def.rest_density - 1.0);
		worst_rho = dr > worst_rho ? dr : worst_rho;
	}
	printf("%s through the seam: %u steps, t = %g s, worst position %.3g m, speed %.3g, density %.3g\n",
	       solver == HSPH_SOLVER_DFSPH ? "dfsph" : "wcsph", steps, t, worst_x, worst_v, worst_rho);
	ck_assert_msg(worst_x <= 1e-6, "a particle is %g m from x0 + U t", worst_x);
	ck_assert_msg(worst_v <= 1e-4, "speed changed by %g", worst_v);
	ck_assert_msg(worst_rho <= 1e-4, "density off rest by %g", worst_rho);
	free(p);
	free(pos);
	free(vel);
	hsph_world_destroy(w);
}

START_TEST(test_moving_through_the_seam)
{
	check_moving_through(HSPH_SOLVER_WCSPH);
	check_moving_through(HSPH_SOLVER_DFSPH);
}
END_TEST

// A lattice filling a fully periodic box has no boundary at all: it starts at rest density (the
// particle mass is the lattice's, world.c) and must stay there at rest. Tolerances: density within
// 1e-5 of rho0 after 300 steps, and speeds no larger than twice those of the same lattice in the
// closed box (walls on every face), which are float noise: the sums of a lattice in float leave
// ~1e-5 m/s (1e-6 of the sound speed) there. (A bound of 1e-5 m/s, set first, was below that floor:
// the closed box itself reached 1.5e-5 m/s with wcsph.)
static void rest_run(int solver, unsigned axes, double *worst_rho, double *v_max)
{
	const int n[3] = { 10, 9, 8 };
	hsph_world *w = make_world(axes, n, 2, solver);
	hsph_block_def b;
	hsph_block_def_init(&b, sizeof b);
	for (int a = 0; a < 3; ++a)
		b.max[a] = (float)n[a] * DX;
	size_t added = 0;
	ck_assert_int_eq(hsph_world_add_block(w, &b, &added), HSPH_OK);
	ck_assert_uint_eq(added, 720);
	for (int s = 0; s < 300; ++s)
		test_step_ok(w, HSPH_DT_AUTO);
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	*worst_rho = *v_max = 0.0;
	for (size_t i = 0; i < v.count; ++i) {
		double dr = fabs(v.density[i] / w->def.rest_density - 1.0);
		*worst_rho = dr > *worst_rho ? dr : *worst_rho;
		double s = sqrt((double)v.vx[i] * v.vx[i] + (double)v.vy[i] * v.vy[i] + (double)v.vz[i] * v.vz[i]);
		*v_max = s > *v_max ? s : *v_max;
	}
	hsph_world_destroy(w);
}

static void check_rest(int solver)
{
	double rho_p, v_p, rho_c, v_c;
	rest_run(solver, HSPH_PERIODIC_X | HSPH_PERIODIC_Y | HSPH_PERIODIC_Z, &rho_p, &v_p);
	rest_run(solver, 0, &rho_c, &v_c);
	printf("%s lattice at rest: periodic density within %.3g of rho0, v_max %.3g m/s; closed box %.3g, %.3g m/s\n",
	       solver == HSPH_SOLVER_DFSPH ? "dfsph" : "wcsph", rho_p, v_p, rho_c, v_c);
	ck_assert_msg(rho_p <= 1e-5, "density off rest by %g", rho_p);
	ck_assert_msg(v_p <= 2.0 * v_c + 1e-9, "v_max %g m/s, the closed box's %g", v_p, v_c);
}

START_TEST(test_lattice_rests_in_periodic_box)
{
	check_rest(HSPH_SOLVER_WCSPH);
	check_rest(HSPH_SOLVER_DFSPH);
}
END_TEST

// A jittered lattice with random velocities in a fully periodic box: every pair force is
// antisymmetric, across the seams too (i sees x_j - L, j sees x_i + L), and nothing outside acts, so
// the total momentum stays what it was. Tolerance 1e-5 of sum m |v| over 200 steps (float rounding of
// the pair terms, summed in double). Returns the world for the thread comparison.
static hsph_world *random_flow(int threads, int solver, int steps)
{
	const int n[3] = { 9, 8, 7 };
	const size_t count = 9 * 8 * 7;
	hsph_world *w = make_world(HSPH_PERIODIC_X | HSPH_PERIODIC_Y | HSPH_PERIODIC_Z, n, threads, solver);
	float *pos = malloc(3 * count * sizeof *pos), *vel = malloc(3 * count * sizeof *vel);
	lattice(n, 0.2, 3, pos);
	uint64_t seed = 11;
	for (size_t i = 0; i < 3 * count; ++i)
		vel[i] = (float)(0.1 * (2.0 * next_uniform(&seed) - 1.0)) + (i % 3 == 0 ? 0.2f : 0.0f);
	add(w, count, pos, vel);
	free(pos);
	free(vel);
	for (int s = 0; s < steps; ++s)
		test_step_ok(w, HSPH_DT_AUTO);
	return w;
}

static void momentum(const hsph_world *w, double p[3], double *scale)
{
	hsph_particle_view v;
	hsph_world_get_particles(w, &v, sizeof v);
	p[0] = p[1] = p[2] = *scale = 0.0;
	const double m = w->sph.mass; // one phase
	for (size_t i = 0; i < v.count; ++i) {
		p[0] += m * v.vx[i];
		p[1] += m * v.vy[i];
		p[2] += m * v.vz[i];
		*scale += m * sqrt((double)v.vx[i] * v.vx[i] + (double)v.vy[i] * v.vy[i] + (double)v.vz[i] * v.vz[i]);
	}
}

static void check_momentum(int solver)
{
	hsph_world *w = random_flow(1, solver, 0);
	double p0[3], s0, p1[3], s1;
	// The velocities the particles were given (a dfsph step's divergence solve starts from them).
	momentum(w, p0, &s0);
	for (int s = 0; s < 200; ++s)
		test_step_ok(w, HSPH_DT_AUTO);
	momentum(w, p1, &s1);
	double worst = 0.0;
	for (int a = 0; a < 3; ++a)
		worst = fabs(p1[a] - p0[a]) > worst ? fabs(p1[a] - p0[a]) : worst;
	printf("%s periodic momentum: |P - P0| = %.3g of sum m |v| (P0 = %.4g %.4g %.4g kg m/s)\n",
	       solver == HSPH_SOLVER_DFSPH ? "dfsph" : "wcsph", worst / s0, p0[0], p0[1], p0[2]);
	ck_assert_msg(worst <= 1e-5 * s0, "momentum changed by %g of sum m |v|", worst / s0);
	hsph_world_destroy(w);
}

START_TEST(test_momentum_conserved_across_seams)
{
	check_momentum(HSPH_SOLVER_WCSPH);
	check_momentum(HSPH_SOLVER_DFSPH);
}
END_TEST

// The same periodic flow on 1 and 2 threads: the same bits, particle by particle.
static void check_threads(int solver)
{
	hsph_world *a = random_flow(1, solver, 150), *b = random_flow(2, solver, 150);
	hsph_particle_view va, vb;
	hsph_world_get_particles(a, &va, sizeof va);
	hsph_world_get_particles(b, &vb, sizeof vb);
	ck_assert_uint_eq(va.count, vb.count);
	for (size_t i = 0; i < va.count; ++i) {
		ck_assert_uint_eq(va.id[i], vb.id[i]);
		ck_assert(memcmp(&va.x[i], &vb.x[i], sizeof(float)) == 0 && memcmp(&va.y[i], &vb.y[i], sizeof(float)) == 0 &&
		          memcmp(&va.z[i], &vb.z[i], sizeof(float)) == 0 && memcmp(&va.vx[i], &vb.vx[i], sizeof(float)) == 0 &&
		          memcmp(&va.density[i], &vb.density[i], sizeof(float)) == 0);
	}
	ck_assert(hsph_world_time(a) == hsph_world_time(b));
	hsph_world_destroy(a);
	hsph_world_destroy(b);
}

START_TEST(test_threads_bitwise)
{
	check_threads(HSPH_SOLVER_WCSPH);
	check_threads(HSPH_SOLVER_DFSPH);
}
END_TEST

// The scene key, the definition's check, and what a periodic world refuses.
// A rigid tube periodic along its axis (src/boundary/coupling_sampling.c: the pseudo-particles near a
// seam have images beyond the other face, and the tube's cut end faces are no wall): one cell of
// length L and the same tube and fluid twice over in a cell of 2 L are the same periodic system, so
// after a step every particle of the first has the velocity of both its copies in the second, to the
// float rounding of sums taken in another order. A missing or misplaced image (a wall that ends at
// the seam) would pull the particles near the seam apart from those in the middle.
static hsph_world *tube_world(int cells, int threads)
{
	const float radius = 3.0f * DX, wall = 1.5f * DX, centre = 7.0f * DX, length = (float)cells * DX;
	const int box[3] = { cells, 14, 14 }; // 2 centre across
	hsph_world *w = make_world(HSPH_PERIODIC_X, box, threads, HSPH_SOLVER_WCSPH);
	char error[512];
	hsph_tube_mesh_params tp;
	memset(&tp, 0, sizeof tp);
	tp.origin[1] = tp.origin[2] = centre;
	tp.inner_radius = radius;
	tp.wall_thickness = wall;
	tp.length = length;
	tp.segments_around = 16;
	tp.segments_along = (uint32_t)cells;
	tp.layers = 1;
	hsph_mesh_data data;
	memset(&data, 0, sizeof data);
	ck_assert_msg(hsph_mesh_generate_tube(&tp, &data, error, sizeof error) == HSPH_OK, "%s", error);
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.node_count = data.node_count;
	md.nodes = data.nodes;
	md.tet_count = data.tet_count;
	md.tets = data.tets;
	md.rigid = 1;
	ck_assert_msg(hsph_world_add_mesh(w, &md, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
	hsph_mesh_data_free(&data);
	// The lattice sites within the lumen, each cell of the fluid with an axial velocity that changes
	// along the first L (so that the flow through the seam is not uniform), repeated every 6 DX.
	float pos[3 * 512], vel[3 * 512];
	size_t n = 0;
	for (int x = 0; x < cells; ++x)
		for (int y = -3; y < 3; ++y)
			for (int z = -3; z < 3; ++z) {
				const float py = ((float)y + 0.5f) * DX, pz = ((float)z + 0.5f) * DX;
				if (py * py + pz * pz > (radius - 0.5f * DX) * (radius - 0.5f * DX))
					continue;
				pos[3 * n] = ((float)x + 0.5f) * DX;
				pos[3 * n + 1] = centre + py;
				pos[3 * n + 2] = centre + pz;
				vel[3 * n] = 0.01f * sinf(2.0f * (float)M_PI * (float)(x % 6) / 6.0f) * (1.0f + py / radius);
				vel[3 * n + 1] = vel[3 * n + 2] = 0.0f;
				++n;
			}
	add(w, n, pos, vel);
	return w;
}

// Velocities and densities by particle id (ids are given in the order added).
static void velocities_by_id(const hsph_world *w, float *v, float *density)
{
	hsph_particle_view view;
	hsph_world_get_particles(w, &view, sizeof view);
	for (size_t i = 0; i < view.count; ++i) {
		v[3 * view.id[i]] = view.vx[i];
		v[3 * view.id[i] + 1] = view.vy[i];
		v[3 * view.id[i] + 2] = view.vz[i];
		if (density)
			density[view.id[i]] = view.density[i];
	}
}

START_TEST(test_tube_across_the_seam)
{
	hsph_world *one = tube_world(6, 1), *two = tube_world(12, 1);
	hsph_particle_view view;
	hsph_world_get_particles(one, &view, sizeof view);
	const size_t n = view.count;
	float v0[3 * 256], v1[3 * 256], v2[3 * 512], rho1[256], rho2[512];
	ck_assert_uint_le(n, 256);
	velocities_by_id(one, v0, NULL);
	for (int step = 0; step < 3; ++step) {
		ck_assert_msg(hsph_world_step(one, 2e-5) == HSPH_OK, "%s", hsph_world_last_error(one));
		ck_assert_msg(hsph_world_step(two, 2e-5) == HSPH_OK, "%s", hsph_world_last_error(two));
	}
	velocities_by_id(one, v1, rho1);
	velocities_by_id(two, v2, rho2);
	// The densities (the wall's share included: without the images the particles within h of the seam
	// and of the wall missed up to 1.4 %), then the velocities (rounding measured: 2e-4 of their change).
	double worst_density = 0.0;
	for (size_t i = 0; i < n; ++i)
		for (int copy = 0; copy < 2; ++copy)
			worst_density = fmax(worst_density, fabs((double)rho2[n * (size_t)copy + i] - rho1[i]) / rho1[i]);
	ck_assert_msg(worst_density < 1e-5, "cell of L against 2 L: densities %.3g apart (relative)", worst_density);
	// Cell of 12: the first 6 slices' particles have the ids of the cell of 6, the next 6 follow.
	double change = 0.0, worst = 0.0;
	for (size_t i = 0; i < 3 * n; ++i)
		change = fmax(change, fabs((double)v1[i] - v0[i]));
	for (size_t i = 0; i < 3 * n; ++i)
		for (int copy = 0; copy < 2; ++copy)
			worst = fmax(worst, fabs((double)v2[3 * n * (size_t)copy + i] - v1[i]));
	ck_assert_msg(change > 1e-4, "the step changed the velocities by %.3g m/s only", change);
	ck_assert_msg(worst <= 1e-3 * change, "cell of L against 2 L: %.3g m/s apart (the step changed them by %.3g)",
	              worst, change);
	hsph_world_destroy(one);
	hsph_world_destroy(two);
	// 1 and 2 threads: the same bits.
	hsph_world *a = tube_world(6, 1), *b = tube_world(6, 2);
	for (int step = 0; step < 3; ++step) {
		ck_assert(hsph_world_step(a, 2e-5) == HSPH_OK);
		ck_assert(hsph_world_step(b, 2e-5) == HSPH_OK);
	}
	velocities_by_id(a, v1, NULL);
	velocities_by_id(b, v2, NULL);
	ck_assert(memcmp(v1, v2, 3 * n * sizeof *v1) == 0);
	hsph_world_destroy(a);
	hsph_world_destroy(b);
}
END_TEST

START_TEST(test_key_and_refusals)
{
	static const char good[] = "[domain]\nmin = 0 0 0\nmax = 0.01 0.01 0.01\nperiodic = x z\n[block b]\nmin = 0 0 0\nmax = 0.01 0.01 0.01\n";
	hsph_scene *scene = NULL;
	char error[512];
	ck_assert_msg(hsph_scene_parse(good, sizeof good - 1, "good.ini", &scene, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(hsph_scene_world_def(scene)->periodic_axes, HSPH_PERIODIC_X | HSPH_PERIODIC_Z);
	hsph_scene_destroy(scene);
	static const char none[] = "[domain]\nperiodic = none\n[block b]\nmin = 0 0 0\nmax = 0.01 0.01 0.01\n";
	ck_assert_msg(hsph_scene_parse(none, sizeof none - 1, "none.ini", &scene, error, sizeof error) == HSPH_OK, "%s", error);
	ck_assert_uint_eq(hsph_scene_world_def(scene)->periodic_axes, 0);
	hsph_scene_destroy(scene);
	static const char *const bad[] = { "[domain]\nperiodic = x w\n", "[domain]\nperiodic = x x\n", "[domain]\nperiodic =\n",
		                               "[domain]\nperiodic = none y\n" };
	for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
		scene = NULL;
		hsph_result r = hsph_scene_parse(bad[k], strlen(bad[k]), "bad.ini", &scene, error, sizeof error);
		ck_assert_msg(r != HSPH_OK, "accepted: %s", bad[k]);
		ck_assert_msg(strstr(error, "bad.ini:2:") && strstr(error, "periodic"), "message: %s", error);
		hsph_scene_destroy(scene);
	}
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	ck_assert_uint_eq(def.periodic_axes, 0);
	def.periodic_axes = 8;
	hsph_world *w = NULL;
	ck_assert_int_eq(hsph_world_create(&def, &w, error, sizeof error), HSPH_ERROR_INVALID_ARGUMENT);
	ck_assert_msg(strstr(error, "periodic_axes = 0x8"), "message: %s", error);
	def.periodic_axes = HSPH_PERIODIC_Y;
	ck_assert_int_eq(hsph_world_create(&def, &w, error, sizeof error), HSPH_OK);
	// A tissue tet reaching the seam of the periodic y axis: refused with a message that says why (the
	// FEM does not join a mesh across a seam); the same tet strictly inside, or rigid, is accepted.
	float nodes[12] = { 0.02f, 0.0f, 0.02f, 0.04f, 0.0f, 0.02f, 0.02f, 0.02f, 0.02f, 0.02f, 0.0f, 0.04f };
	const uint32_t tets[4] = { 0, 1, 2, 3 };
	hsph_mesh_def md;
	hsph_mesh_def_init(&md, sizeof md);
	md.node_count = 4;
	md.nodes = nodes;
	md.tet_count = 1;
	md.tets = tets;
	md.name = "cut";
	ck_assert_int_eq(hsph_world_add_mesh(w, &md, NULL), HSPH_ERROR_UNSUPPORTED);
	ck_assert_msg(strstr(hsph_world_last_error(w), "seam of the periodic y axis") && strstr(hsph_world_last_error(w), "rigid"),
	              "message: %s", hsph_world_last_error(w));
	md.rigid = 1;
	ck_assert_msg(hsph_world_add_mesh(w, &md, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
	md.rigid = 0;
	md.name = "inside";
	for (int k = 0; k < 4; ++k)
		nodes[3 * k + 1] += 0.01f;
	ck_assert_msg(hsph_world_add_mesh(w, &md, NULL) == HSPH_OK, "%s", hsph_world_last_error(w));
	// Wrapping: only the periodic axis changes.
	float p[6] = { -0.01f, -0.01f, 0.2f, 0.05f, 0.1f, 0.05f };
	ck_assert_int_eq(hsph_world_wrap_points(w, p, 2), HSPH_OK);
	ck_assert(p[0] == -0.01f && p[2] == 0.2f && p[3] == 0.05f && p[5] == 0.05f);
	ck_assert_msg(fabsf(p[1] - 0.09f) < 1e-7f && p[4] >= 0.0f && p[4] < 0.1f, "wrapped y: %.9g %.9g", p[1], p[4]);
	hsph_world_destroy(w);
}
END_TEST

Suite *periodic_suite(void)
{
	Suite *s = suite_create("periodic");
	TCase *tc = tcase_create("core");
	tcase_set_timeout(tc, 120);
	tcase_add_test(tc, test_lists_see_across_the_seam);
	tcase_add_test(tc, test_density_equals_unwrapped_copy);
	tcase_add_test(tc, test_moving_through_the_seam);
	tcase_add_test(tc, test_lattice_rests_in_periodic_box);
	tcase_add_test(tc, test_momentum_conserved_across_seams);
	tcase_add_test(tc, test_threads_bitwise);
	tcase_add_test(tc, test_key_and_refusals);
	tcase_add_test(tc, test_tube_across_the_seam);
	suite_add_tcase(s, tc);
	return s;
}
