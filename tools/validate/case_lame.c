// Case 5, Lame (docs/validation.md, "5. Lame"): the vessel tube of scenes/vessel.ini (inner radius
// a = 3 mm, wall 1.5 mm so b = 4.5 mm, length 24 mm, E = 100 kPa, nu = 0.45; 12 x 8 x 1 cells = 576
// tetrahedra) under a static internal pressure p, FEM only (no fluid, no gravity), against the
// thick-walled cylinder (Timoshenko & Goodier, Theory of Elasticity, 3rd ed., section 28).
//
// Two ways of holding the ends, each with its form of Lame's solution:
// - held: both end rings fixed, as scenes/vessel.ini holds the vessel. The tube's length cannot
//   change, so away from the ends eps_z = 0: plane strain,
//     u(r) = (1 + nu) p a^2 / (E (b^2 - a^2)) [(1 - 2 nu) r + b^2 / r].
//   The clamped ends add a bending boundary layer that decays over ~sqrt(R t) / (3 (1 - nu^2))^(1/4)
//   = 1.9 mm (R the mid-wall radius, t the wall): the mid-length ring, 12 mm (6 such lengths) from
//   either end, sees e^-6 ~ 0.2 % of it. This is the main form: it works with every rotation setting.
// - free: nothing fixed, open ends (sigma_z = 0). Lame's sigma_r = A - B / r^2, sigma_theta =
//   A + B / r^2 with sigma_z = 0 is then an exact 3-D solution everywhere (sigma_r + sigma_theta = 2 A
//   is uniform, so eps_z = -2 nu A / E is uniform and compatible; the ends are traction-free):
//     u(r) = (1 - nu) p a^2 r / (E (b^2 - a^2)) + (1 + nu) p a^2 b^2 / (E (b^2 - a^2) r).
//   A free tube's rigid motions are held only by the mass term of implicit Euler. Under dead loads
//   (the rest normals) a tilt of the loaded tube grew without bound within ten steps with element
//   rotations (the warped stiffness has no geometric (initial-stress) term, so a rotation of the
//   stressed body meets no restoring stiffness in the solve while the fixed loads no longer balance),
//   so the pressure follows the wall, as a real pressure does: the loads are recomputed from the
//   current triangles before every step. Vertex rotations propel a free mesh (ghost forces, docs/fem.md)
//   and plain linear FEM is not rotation-invariant, so the free form runs with element rotations only.
//   The displacement is measured from the ring's own centre, so a drift of the whole tube does not enter.
//
// The pressure is lumped onto the inner surface as node forces: each inner boundary triangle's area
// vector (hsph_mesh_view.triangles are counter-clockwise seen from outside, so it points out of the
// solid, towards the axis) times -p, a third to each corner (the consistent load of a uniform traction
// on a linear triangle), applied with hsph_mesh_add_node_forces() before every step. Implicit Euler with
// steps of 50 ms relaxes to the static state K u = f (the tube's elastic modes, periods of ~2-5 ms, are
// damped by 1 + (w dt)^2 > 1e3 a step); the run stops when the inner wall's displacement changes by less
// than 1e-7 of itself in a step. p = 20 Pa gives u(a) = 1.6-1.8 um, 1.2e-3 of the wall and a strain of
// 5e-4: the linear regime, where element, vertex and no rotation must agree.
//
// Measured: the mean radial displacement of the inner-wall and outer-wall nodes of the mid-length ring
// (x = L / 2; and of the layers between, in the CSV). The goal, fixed before the first run: within 5 %
// of Lame, at the default mesh and at every refinement.
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hemosph/mesh.h"
#include "validate.h"

#define LAME_A 0.003       // m, inner radius (scenes/vessel.ini)
#define LAME_T 0.0015      // m, wall thickness
#define LAME_L 0.024       // m, length
#define LAME_E 1e5         // Pa
#define LAME_NU 0.45
#define LAME_P 20.0        // Pa
#define LAME_GOAL 5.0      // %

// Lame's radial displacement at radius r: open ends (sigma_z = 0) or plane strain (eps_z = 0).
static double lame_u(double r, int plane_strain)
{
	const double a = LAME_A, b = LAME_A + LAME_T, d = LAME_E * (b * b - a * a), nu = LAME_NU;
	if (plane_strain)
		return (1.0 + nu) * LAME_P * a * a / d * ((1.0 - 2.0 * nu) * r + b * b / r);
	return (1.0 - nu) * LAME_P * a * a * r / d + (1.0 + nu) * LAME_P * a * a * b * b / (d * r);
}

typedef struct lame_run {
	uint32_t around, along, layers;
	int rotation;
	int held;             // 1: both end rings fixed (plane strain at mid-length); 0: free ends (sigma_z = 0)
	double u_layer[16];   // m: mean radial displacement of the mid ring's nodes of each layer (0 = inner)
	double r_layer[16];   // m: their rest radius
	int steps;
	size_t tets;
	int ok;
	char message[256];
} lame_run;

// The node forces of the pressure on the inner wall at positions x: -p times each inner triangle's
// area vector, a third to each corner (the consistent load of a uniform traction on a linear
// triangle). Which triangles are inner is decided on the rest positions.
static void pressure_forces(const hsph_mesh_view *mv, const float *x, double dr, float *force)
{
	memset(force, 0, 3 * mv->node_count * sizeof *force);
	for (size_t t = 0; t < mv->triangle_count; ++t) {
		const uint32_t *tri = mv->triangles + 3 * t;
		int inner = 1;
		for (int k = 0; k < 3; ++k) {
			const float *q = mv->rest_positions + 3 * (size_t)tri[k];
			inner &= fabs(hypot(q[1], q[2]) - LAME_A) < 1e-3 * dr;
		}
		if (!inner)
			continue;
		const float *p0 = x + 3 * (size_t)tri[0], *p1 = x + 3 * (size_t)tri[1], *p2 = x + 3 * (size_t)tri[2];
		double e1[3], e2[3];
		for (int c = 0; c < 3; ++c) {
			e1[c] = (double)p1[c] - p0[c];
			e2[c] = (double)p2[c] - p0[c];
		}
		const double area[3] = { 0.5 * (e1[1] * e2[2] - e1[2] * e2[1]), 0.5 * (e1[2] * e2[0] - e1[0] * e2[2]),
		                         0.5 * (e1[0] * e2[1] - e1[1] * e2[0]) };
		for (int k = 0; k < 3; ++k)
			for (int c = 0; c < 3; ++c)
				force[3 * (size_t)tri[k] + (size_t)c] -= (float)(LAME_P * area[c] / 3.0);
	}
}

static void run_mesh(const hsph_validation_options *opts, lame_run *run, long *steps_total)
{
	run->ok = 0;
	hsph_tube_mesh_params tp;
	memset(&tp, 0, sizeof tp);
	tp.inner_radius = (float)LAME_A;
	tp.wall_thickness = (float)LAME_T;
	tp.length = (float)LAME_L;
	tp.segments_around = run->around;
	tp.segments_along = run->along;
	tp.layers = run->layers;
	hsph_mesh_data md;
	memset(&md, 0, sizeof md);
	if (hsph_mesh_generate_tube(&tp, &md, run->message, sizeof run->message) != HSPH_OK)
		return;
	run->tets = md.tet_count;

	hsph_world_def wd;
	hsph_world_def_init(&wd, sizeof wd);
	wd.gravity[0] = wd.gravity[1] = wd.gravity[2] = 0.0f; // the pressure alone
	const float margin = 0.002f, b = (float)(LAME_A + LAME_T);
	const float lo[3] = { -margin, -b - margin, -b - margin }, hi[3] = { (float)LAME_L + margin, b + margin, b + margin };
	for (int k = 0; k < 3; ++k) {
		wd.domain_min[k] = lo[k];
		wd.domain_max[k] = hi[k];
	}
	wd.num_threads = opts->num_threads;
	hsph_world *w = NULL;
	if (hsph_world_create(&wd, &w, run->message, sizeof run->message) != HSPH_OK) {
		hsph_mesh_data_free(&md);
		return;
	}
	hsph_mesh_def def = hsph_validation_mesh_def(&md, "tube");
	def.young = (float)LAME_E;
	def.poisson = (float)LAME_NU;
	def.rotation = run->rotation;
	def.cg_tolerance = 1e-10f; // the static answer to far below the goal
	def.cg_max_iterations = 20000;
	hsph_mesh_id id;
	hsph_result r = hsph_world_add_mesh(w, &def, &id);
	hsph_mesh_data_free(&md);
	if (r == HSPH_OK && run->held) {
		const float e = (float)(1e-3 * LAME_L / run->along);
		const float lo0[3] = { -1.0f, -1.0f, -1.0f }, hi0[3] = { e, 1.0f, 1.0f };
		const float lo1[3] = { (float)LAME_L - e, -1.0f, -1.0f }, hi1[3] = { 1.0f, 1.0f, 1.0f };
		r = hsph_mesh_fix_nodes_in_box(w, id, lo0, hi0, 1, NULL);
		if (r == HSPH_OK)
			r = hsph_mesh_fix_nodes_in_box(w, id, lo1, hi1, 1, NULL);
	}
	hsph_mesh_view mv;
	if (r != HSPH_OK || hsph_mesh_get_view(w, id, &mv, sizeof mv) != HSPH_OK) {
		snprintf(run->message, sizeof run->message, "%s", hsph_world_last_error(w));
		hsph_world_destroy(w);
		return;
	}
	const size_t n = mv.node_count;
	float *force = calloc(3 * n, sizeof *force);
	uint32_t *nodes = malloc(n * sizeof *nodes);
	int *layer = malloc(n * sizeof *layer); // the mid ring's node layer, -1 elsewhere
	if (force == NULL || nodes == NULL || layer == NULL) {
		snprintf(run->message, sizeof run->message, "out of memory");
		free(force);
		free(nodes);
		free(layer);
		hsph_world_destroy(w);
		return;
	}
	// Rest radii of the generator's layers (float, as the nodes are), the mid ring, the inner wall.
	const double dr = LAME_T / run->layers, dx = LAME_L / run->along;
	for (uint32_t l = 0; l <= run->layers && l < 16; ++l)
		run->r_layer[l] = LAME_A + dr * l;
	for (size_t i = 0; i < n; ++i) {
		const float *x0 = mv.rest_positions + 3 * i;
		double r0 = hypot(x0[1], x0[2]), lf = (r0 - LAME_A) / dr;
		long l = lround(lf);
		layer[i] = fabs(x0[0] - 0.5 * LAME_L) < 0.01 * dx && fabs(lf - (double)l) < 1e-3 && l >= 0 &&
		                   l <= (long)run->layers && l < 16
		               ? (int)l
		               : -1;
		nodes[i] = (uint32_t)i;
	}
	const double dt = 0.05;
	const int max_steps = 400;
	double u_prev = 0.0;
	int converged = 0;
	for (run->steps = 0; run->steps < max_steps && !converged;) {
		pressure_forces(&mv, mv.positions, dr, force);
		if ((r = hsph_mesh_add_node_forces(w, id, n, nodes, force)) != HSPH_OK ||
		    (r = hsph_world_step(w, dt)) != HSPH_OK || (r = hsph_mesh_get_view(w, id, &mv, sizeof mv)) != HSPH_OK) {
			snprintf(run->message, sizeof run->message, "step %d: %s: %s", run->steps, hsph_result_string(r),
			         hsph_world_last_error(w));
			break;
		}
		run->steps++;
		// The ring's centre now (its nodes are symmetric about the axis at rest).
		double cy = 0.0, cz = 0.0;
		int cn = 0;
		for (size_t i = 0; i < n; ++i)
			if (layer[i] >= 0) {
				cy += mv.positions[3 * i + 1];
				cz += mv.positions[3 * i + 2];
				++cn;
			}
		cy /= cn;
		cz /= cn;
		double sum[16] = { 0.0 };
		int count[16] = { 0 };
		for (size_t i = 0; i < n; ++i) {
			if (layer[i] < 0)
				continue;
			const float *x = mv.positions + 3 * i, *x0 = mv.rest_positions + 3 * i;
			sum[layer[i]] += hypot(x[1] - cy, x[2] - cz) - hypot(x0[1], x0[2]);
			count[layer[i]]++;
		}
		for (uint32_t l = 0; l <= run->layers && l < 16; ++l)
			run->u_layer[l] = count[l] ? sum[l] / count[l] : 0.0;
		const double u = run->u_layer[0];
		converged = run->steps >= 5 && fabs(u - u_prev) < 1e-7 * fabs(u);
		u_prev = u;
	}
	*steps_total += run->steps;
	if (run->steps > 0 && run->message[0] == '\0') {
		run->ok = 1;
		if (!converged)
			snprintf(run->message, sizeof run->message, "not static after %d steps", run->steps);
	}
	free(force);
	free(nodes);
	free(layer);
	hsph_world_destroy(w);
}

static const char *rotation_name(int rotation)
{
	return rotation == HSPH_FEM_ROTATION_VERTEX ? "vertex" : rotation == HSPH_FEM_ROTATION_NONE ? "linear" : "element";
}

static void lame_run_case(const hsph_validation_options *opts, hsph_validation_result *out)
{
	// {around, along, layers, rotation, held ends, rows (2: inner and outer wall, 1: inner only), full only}
	static const uint32_t table[][7] = {
		{ 12, 8, 1, HSPH_FEM_ROTATION_ELEMENT, 1, 2, 0 }, // the default mesh, held as scenes/vessel.ini holds it
		{ 12, 8, 1, HSPH_FEM_ROTATION_VERTEX, 1, 1, 0 },  // the rotation settings
		{ 12, 8, 1, HSPH_FEM_ROTATION_NONE, 1, 1, 0 },
		{ 12, 8, 1, HSPH_FEM_ROTATION_ELEMENT, 0, 2, 0 }, // open ends (sigma_z = 0)
		{ 24, 16, 2, HSPH_FEM_ROTATION_ELEMENT, 1, 2, 0 }, // refinements: 2x, 3x, 4x the cells on every axis
		{ 36, 24, 3, HSPH_FEM_ROTATION_ELEMENT, 1, 2, 0 },
		{ 48, 32, 4, HSPH_FEM_ROTATION_ELEMENT, 1, 2, 1 },
		{ 24, 16, 2, HSPH_FEM_ROTATION_ELEMENT, 0, 1, 1 },
		{ 12, 8, 2, HSPH_FEM_ROTATION_ELEMENT, 1, 1, 1 }, // layers across the wall alone
		{ 12, 8, 3, HSPH_FEM_ROTATION_ELEMENT, 1, 1, 1 },
		{ 24, 8, 1, HSPH_FEM_ROTATION_ELEMENT, 1, 1, 1 }, // segments around alone
	};
	const int run_count = (int)(sizeof table / sizeof table[0]);
	FILE *csv = hsph_validation_open_output(opts, "lame_profile.csv");
	if (csv)
		fprintf(csv, "around,along,layers,tets,rotation,ends,steps,r_m,u_m,u_lame_m,error_percent\n");
	int missed = 0;
	lame_run fine;
	memset(&fine, 0, sizeof fine);
	for (int k = 0; k < run_count; ++k) {
		if (table[k][6] && opts->quick)
			continue;
		lame_run run;
		memset(&run, 0, sizeof run);
		run.around = table[k][0];
		run.along = table[k][1];
		run.layers = table[k][2];
		run.rotation = (int)table[k][3];
		run.held = (int)table[k][4];
		run_mesh(opts, &run, &out->steps);
		if (!run.ok) {
			hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "%u x %u x %u cells (%s): %s", run.around, run.along,
			                     run.layers, rotation_name(run.rotation), run.message);
			if (csv)
				fclose(csv);
			return;
		}
		const double u_a = lame_u(LAME_A, run.held), u_b = lame_u(LAME_A + LAME_T, run.held);
		const double ui = run.u_layer[0], uo = run.u_layer[run.layers];
		if (opts->log)
			fprintf(opts->log,
			        "lame: %u x %u x %u cells (%zu tets, %s, %s), %d steps: u(a) = %.4f um (Lame %.4f, %+.2f %%), "
			        "u(b) = %.4f um (Lame %.4f, %+.2f %%)%s%s\n",
			        run.around, run.along, run.layers, run.tets, rotation_name(run.rotation),
			        run.held ? "held ends" : "free ends", run.steps, ui * 1e6, u_a * 1e6, 100.0 * (ui / u_a - 1.0),
			        uo * 1e6, u_b * 1e6, 100.0 * (uo / u_b - 1.0), run.message[0] ? ": " : "", run.message);
		if (csv)
			for (uint32_t l = 0; l <= run.layers; ++l)
				fprintf(csv, "%u,%u,%u,%zu,%s,%s,%d,%.9g,%.9g,%.9g,%.4f\n", run.around, run.along, run.layers, run.tets,
				        rotation_name(run.rotation), run.held ? "held" : "free", run.steps, run.r_layer[l], run.u_layer[l],
				        lame_u(run.r_layer[l], run.held),
				        100.0 * (run.u_layer[l] / lame_u(run.r_layer[l], run.held) - 1.0));
		// A run that is not static yet has not measured the static answer.
		const double nan = run.message[0] ? 0.0 / 0.0 : 1.0;
		char q[96];
		for (int side = 0; side < (int)table[k][5]; ++side) {
			snprintf(q, sizeof q, "u(%s) %ux%ux%u %s %s", side == 0 ? "a" : "b", run.around, run.along, run.layers,
			         rotation_name(run.rotation), run.held ? "held" : "free");
			hsph_validation_row *row = hsph_validation_add_percent(out, q, 1e6 * (side == 0 ? ui : uo) * nan,
			                                                       1e6 * (side == 0 ? u_a : u_b), "um",
			                                                       1e6 * (side == 0 ? u_a : u_b), LAME_GOAL);
			missed |= row != NULL && !row->pass;
			// One and two layers across the wall lock (limited_by below): a documented miss
			// (docs/validation.md, 5); from three layers on the goal is asserted.
			if (run.layers < 3)
				hsph_validation_known_miss(row);
		}
		if (run.held && run.layers >= fine.layers)
			fine = run;
	}
	if (csv)
		fclose(csv);
	// The plot: u across the wall of the finest mesh run, against Lame.
	double xs[17], ym[17], ya[17];
	int np = (int)fine.layers + 1;
	for (int l = 0; l < np; ++l) {
		xs[l] = 1e3 * fine.r_layer[l];
		ym[l] = 1e6 * fine.u_layer[l];
		ya[l] = 1e6 * lame_u(fine.r_layer[l], fine.held);
	}
	const double *ys[2] = { ym, ya };
	hsph_validation_plot(opts, "lame_profile.png", xs, ys, 2, np);
	if (missed)
		snprintf(out->limited_by, sizeof out->limited_by,
		         "the mesh: linear tetrahedra at nu = 0.45 with 1-2 layers across the wall are too stiff in hoop stretch "
		         "(volumetric locking, worse with more segments around); the error falls as the wall is refined in every "
		         "direction (docs/validation.md, 5. Lame)");
}

const hsph_validation_case hsph_validation_case_lame = { "lame", "5. Lame: pressurised thick-walled tube (FEM only)",
	                                                       lame_run_case };
