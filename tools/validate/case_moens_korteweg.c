// Case 6 of issue 22 (docs/validation.md, section 6): the coupled vessel. A pressure pulse runs along
// a fluid-filled compliant tube, and its speed is compared with Moens-Korteweg,
//     c_MK = sqrt(E t / (rho D))                                   (Korteweg 1878, Moens 1878)
// with t the wall thickness and D = 2a the lumen's diameter (the reference fixed before any run; the
// issue's goal is 15 % of it). What the formula leaves out is computed beside it, not used for the
// goal:
// - the wall of the trainer is thick (t / a = 0.5): the quasi-static speed of Bramwell and Hill
//   (1922), c^2 = A / (rho dA/dp) = a / (2 rho du_r/dp), with the Lame displacement of a thick
//   cylinder in plane strain (ends held, as here), u_r(a) = (1+nu) p a^2 / (E (b^2 - a^2))
//   [(1 - 2 nu) a + b^2 / a], is 14 % below c_MK;
// - the wall the fluid meets is the mesh's, not Lame's: the same tube without fluid under a static
//   100 Pa on its inner surface gives the discrete du_r/dp (wall_compliance()), and its
//   Bramwell-Hill speed;
// - the weakly compressible fluid (wcsph) adds its compliance: 1 / c^2 = 1 / c_wall^2 + 1 / c_sound^2
//   (Korteweg's correction), c_sound = sqrt(alpha k) with alpha the gradient correction; dfsph is
//   incompressible;
// - the thin-wall form with the wall tethered axially, c_MK / sqrt(1 - nu^2), is printed too.
// Left out (docs/validation.md says by how much): the wall's inertia (its ring frequency, ~290 Hz,
// is not far above the pulse's ~60-125 Hz) and the fluid's radial inertia (k a ~ 0.7 for the
// pulse's ~27 mm wavelength), both of which slow the pulse by a few per cent.
//
// The setup (all through the public API, as a host builds it):
// - the trainer's vessel cross-section and material (scenes/vessel_flow.ini: a = 3 mm, t = 1.5 mm,
//   12 cells around, 1 across, 3 mm cells along, E = 50 kPa, nu = 0.45, 1060 kg/m^3), made longer
//   with the library's tube generator, 60 mm (quick) or 120 mm (full) against 24 mm, because the
//   formula needs a wavelength much longer than D and a run of stations to fit a slope; both end
//   rings held;
// - the wall's Rayleigh damping nearly off from the launch (alpha = 0, beta = 1e-4 s; the trainer's
//   beta = 0.01 s at the pulse's frequencies, beta omega ~ 5, makes the wall viscous and the wave
//   diffusive: measured, a smooth pulse slowed and spread out); while the fill settles, a wall drag
//   alpha = 300 1/s. The wall steps with every fluid step (step_interval 0: 1 ms would be an
//   eighth of the stroke);
// - the fluid of vessel_flow (dx = 0.6 mm, k = 100 m^2/s^2, blood's viscosity), no gravity (the
//   formula has none) and no surface tension (the lumen is full: no free surface). The lumen is
//   filled with rings one spacing apart (see the fill below for why not the cubic lattice), 2 %
//   closer along the axis than dx: a background pressure of a few hundred Pa that keeps the fluid
//   pressed to the wall (a deficit, clamped to p = 0, would be slack the pulse first has to take
//   up). The fill settles for 6 ms (8 ms full) at a viscosity of 1 Pa s, which damps its own waves
//   along the tube (Poiseuille decay, ~8 nu / a^2 = 900 1/s), then blood's viscosity is back;
// - the drive: a piston, a host surface (a square plate across the lumen, wider than the tube,
//   which the mesh does not see) 1.5 mm inside the first ring, pushed along the axis with a
//   raised-cosine velocity u(t) = U sin^2(pi t / T), T = 8 ms. A piston keeps the pressure positive
//   (p ~ rho c u >= 0), needs no emitter, and works with both solvers (dfsph refuses rigid tools);
//   U gives ~300 Pa (rho c_MK U). The far end is the same plate, still, 1.5 mm inside the last
//   ring, so the tube's annular end faces (pseudo-particles too) are beyond h of the fluid (with
//   the domain's face at the last ring, the fluid in that corner jetted at 1.5 m/s);
// - the measurement: the mean radial displacement of each ring's inner nodes, every step, less its
//   mean over the last 0.5 ms of settling; at each station the time of its steepest rise (the
//   central difference over 1 ms: blind to slow drift, it smooths the wall's ringing; for the
//   raised cosine it is the half-height of the leading edge), within a window that admits speeds
//   from 0.7 to 2 c_MK (it opens after the launch's jolt and closes before the closed end's
//   reflection arrives); the speed is the slope of a least-squares line through
//   (time, position) over the stations from 12 mm to 18 mm before the closed end.
#define _POSIX_C_SOURCE 200809L

#include "cases.h"

#include "hemosph/coupling.h"
#include "hemosph/host.h"
#include "hemosph/mesh.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct mk_setup {
	int cells_along;           // 3 mm cells: the tube's length / 3 mm
	double settle;             // s before the piston moves
} mk_setup;

// The trainer's vessel (scenes/vessel_flow.ini).
#define MK_A 0.003             // m, inner radius
#define MK_T 0.0015            // m, wall thickness
#define MK_CELL 0.003          // m, cell length along the axis (24 mm / 8)
#define MK_AROUND 12
#define MK_E 5.0e4             // Pa
#define MK_NU 0.45
#define MK_RHO 1060.0          // kg/m^3, wall and blood
#define MK_DX 0.0006           // m, fluid spacing
#define MK_K 100.0             // m^2/s^2
#define MK_MU 0.0035           // Pa s
#define MK_MU_SETTLE 1.0       // Pa s, while the fill settles
#define MK_PULSE 0.008         // s, the piston's stroke T
#define MK_P_TARGET 300.0      // Pa, rho c_MK U
#define MK_X_PISTON 0.0015     // m, the piston's rest plane
#define MK_CENTRE 0.007        // m, y and z of the axis
#define MK_FIRST 0.012         // m, first station
#define MK_LAST_GAP 0.018      // m, last station before the closed end
#define MK_HALF 0.0005         // s, half the window of the smoothed slope
#define MK_OVERFILL 0.02       // extra lattice sites along the axis (a background pressure)

typedef struct mk_series {
	int stations;              // rings 0..stations-1
	size_t n, cap;
	double *t;                 // n
	double *xi;                // n * stations: mean radial displacement of each ring's inner nodes, m
} mk_series;

static int series_push(mk_series *s, double t, const double *xi)
{
	if (s->n == s->cap) {
		size_t cap = s->cap ? 2 * s->cap : 1024;
		double *t2 = realloc(s->t, cap * sizeof *t2);
		if (!t2)
			return -1;
		s->t = t2;
		double *x2 = realloc(s->xi, cap * (size_t)s->stations * sizeof *x2);
		if (!x2)
			return -1;
		s->xi = x2;
		s->cap = cap;
	}
	s->t[s->n] = t;
	memcpy(s->xi + s->n * (size_t)s->stations, xi, (size_t)s->stations * sizeof *xi);
	++s->n;
	return 0;
}

// The piston's displacement and velocity at time tau after it starts: u = U sin^2(pi tau / T).
static void piston_motion(double tau, double U, double *x, double *v)
{
	if (tau <= 0.0) {
		*x = 0.0, *v = 0.0;
	} else if (tau >= MK_PULSE) {
		*x = 0.5 * U * MK_PULSE, *v = 0.0;
	} else {
		*x = U * (0.5 * tau - MK_PULSE * sin(2.0 * M_PI * tau / MK_PULSE) / (4.0 * M_PI));
		*v = U * sin(M_PI * tau / MK_PULSE) * sin(M_PI * tau / MK_PULSE);
	}
}

// The arrival at one station: the time of the steepest rise of its radial displacement (the
// central difference over +-`half`, which smooths the wall's own ringing and is blind to a slow
// drift), searched within [t_from, t_to], refined by a parabola through the largest slope and its
// neighbours. For the raised-cosine stroke that is the pulse's half-height on its way up. Returns a
// negative time when the window holds no rise.
static double arrival_time(const mk_series *s, int station, double t_from, double t_to, double half,
                           double *slope_out)
{
	const int S = s->stations;
	size_t lo = 0, hi = 0;
	double best = 0.0, tb = -1.0, prev = 0.0, t_prev = 0.0;
	int have = 0;
	double d_before = 0.0, d_best = 0.0, d_after = 0.0, step = 0.0;
	int after_pending = 0;
	for (size_t i = 0; i < s->n; ++i) {
		double t = s->t[i];
		if (t < t_from + half || t > t_to - half)
			continue;
		while (lo + 1 < s->n && s->t[lo + 1] <= t - half)
			++lo;
		while (hi < s->n && s->t[hi] < t + half)
			++hi;
		if (hi >= s->n)
			break;
		double d = (s->xi[hi * S + station] - s->xi[lo * S + station]) / (s->t[hi] - s->t[lo]);
		if (after_pending) {
			d_after = d;
			after_pending = 0;
		}
		if (d > best) {
			best = d;
			tb = t;
			d_best = d;
			d_before = have ? prev : d;
			step = have ? t - t_prev : 0.0;
			after_pending = 1;
			d_after = d;
		}
		prev = d;
		t_prev = t;
		have = 1;
	}
	*slope_out = best;
	if (tb < 0.0)
		return -1.0;
	double den = d_before - 2.0 * d_best + d_after;
	if (step > 0.0 && den < 0.0) {
		double off = 0.5 * (d_before - d_after) / den;
		if (fabs(off) < 1.0)
			tb += off * step;
	}
	return tb;
}

// The wall alone: the same tube without fluid, ends held, under a uniform pressure p on its inner
// surface (node forces p A / 3 per inner triangle, along minus its outward normal), stepped to rest
// with implicit Euler at 10 ms; returns du_r/dp of the inner nodes of the middle ring (m/Pa), or a
// negative value. This is the wall the fluid meets: through Bramwell-Hill it gives the speed the
// coupled tube would have with an incompressible, inviscid fluid and no wall inertia.
static double wall_compliance(const hsph_tube_mesh_params *tp, const hsph_mesh_def *mdef_in, int rings,
                              const hsph_validation_options *opts, long *steps)
{
	const double p = 100.0; // Pa: linear regime (a strain of 0.5 %)
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.gravity[0] = def.gravity[1] = def.gravity[2] = 0.0f;
	def.domain_min[0] = tp->origin[0] - 0.01f;
	def.domain_min[1] = tp->origin[1] - 0.01f;
	def.domain_min[2] = tp->origin[2] - 0.01f;
	def.domain_max[0] = tp->origin[0] + tp->length + 0.01f;
	def.domain_max[1] = tp->origin[1] + 0.01f;
	def.domain_max[2] = tp->origin[2] + 0.01f;
	def.num_threads = opts->num_threads;
	hsph_world *w = NULL;
	char error[256];
	if (hsph_world_create(&def, &w, error, sizeof error) != HSPH_OK) {
		if (opts->log)
			fprintf(opts->log, "moens_korteweg: the wall alone: %s\n", error);
		return -1.0;
	}
	hsph_mesh_data md;
	memset(&md, 0, sizeof md);
	double result = -1.0;
	uint32_t *nodes = NULL;
	float *forces = NULL;
	if (hsph_mesh_generate_tube(tp, &md, error, sizeof error) != HSPH_OK)
		goto out;
	hsph_mesh_def mdef = *mdef_in;
	mdef.node_count = md.node_count;
	mdef.nodes = md.nodes;
	mdef.tet_count = md.tet_count;
	mdef.tets = md.tets;
	mdef.damping_mass = 0.0f;
	mdef.damping_stiffness = 0.01f; // to rest sooner; the rest state does not depend on it
	hsph_mesh_id mesh;
	if (hsph_world_add_mesh(w, &mdef, &mesh) != HSPH_OK)
		goto out;
	const double L = tp->length;
	const float lo0[3] = { -1.0f, -1.0f, -1.0f }, hi0[3] = { tp->origin[0] + 1e-4f, 1.0f, 1.0f };
	const float lo1[3] = { tp->origin[0] + (float)L - 1e-4f, -1.0f, -1.0f }, hi1[3] = { 1.0f, 1.0f, 1.0f };
	hsph_mesh_fix_nodes_in_box(w, mesh, lo0, hi0, 1, NULL);
	hsph_mesh_fix_nodes_in_box(w, mesh, lo1, hi1, 1, NULL);
	hsph_mesh_view mv;
	hsph_mesh_get_view(w, mesh, &mv, sizeof mv);
	size_t nn = mv.node_count;
	nodes = malloc(nn * sizeof *nodes);
	forces = calloc(3 * nn, sizeof *forces);
	if (!nodes || !forces)
		goto out;
	const double cy = tp->origin[1], cz = tp->origin[2];
	const double r_mid = tp->inner_radius + 0.5 * tp->wall_thickness;
	for (size_t i = 0; i < nn; ++i)
		nodes[i] = (uint32_t)i;
	for (size_t f = 0; f < mv.triangle_count; ++f) {
		const uint32_t *tri = mv.triangles + 3 * f;
		const float *q[3];
		int inner = 1;
		for (int k = 0; k < 3; ++k) {
			q[k] = mv.rest_positions + 3 * tri[k];
			double dy = q[k][1] - cy, dz = q[k][2] - cz;
			if (sqrt(dy * dy + dz * dz) > r_mid)
				inner = 0;
		}
		if (!inner)
			continue;
		double e1[3], e2[3];
		for (int k = 0; k < 3; ++k)
			e1[k] = q[1][k] - q[0][k], e2[k] = q[2][k] - q[0][k];
		// (e1 x e2) / 2 = A n, n the mesh's outward normal (into the lumen); the fluid pushes along -n.
		double an[3] = { 0.5 * (e1[1] * e2[2] - e1[2] * e2[1]), 0.5 * (e1[2] * e2[0] - e1[0] * e2[2]),
		                 0.5 * (e1[0] * e2[1] - e1[1] * e2[0]) };
		for (int k = 0; k < 3; ++k)
			for (int c = 0; c < 3; ++c)
				forces[3 * tri[k] + c] += (float)(-p * an[c] / 3.0);
	}
	for (int it = 0; it < 300; ++it) {
		if (hsph_mesh_add_node_forces(w, mesh, nn, nodes, forces) != HSPH_OK ||
		    hsph_world_step(w, 0.01) != HSPH_OK)
			goto out;
		++*steps;
	}
	hsph_mesh_get_view(w, mesh, &mv, sizeof mv);
	double sum = 0.0;
	int cnt = 0;
	const int mid = rings / 2;
	for (size_t i = 0; i < nn; ++i) {
		const float *r0 = mv.rest_positions + 3 * i, *x = mv.positions + 3 * i;
		double dy0 = r0[1] - cy, dz0 = r0[2] - cz, dy = x[1] - cy, dz = x[2] - cz;
		double rr0 = sqrt(dy0 * dy0 + dz0 * dz0);
		if (rr0 > r_mid || lround((r0[0] - tp->origin[0]) / (L / (rings - 1))) != mid)
			continue;
		sum += sqrt(dy * dy + dz * dz) - rr0;
		++cnt;
	}
	if (cnt > 0)
		result = sum / cnt / p;
out:
	if (result < 0.0 && opts->log)
		fprintf(opts->log, "moens_korteweg: the wall alone: %s\n", w ? hsph_world_last_error(w) : error);
	free(nodes);
	free(forces);
	hsph_mesh_data_free(&md);
	hsph_world_destroy(w);
	return result;
}

static void moens_korteweg_run(const hsph_validation_options *opts, hsph_validation_result *out)
{
	const mk_setup s = opts->quick ? (mk_setup){ 20, 0.006 } : (mk_setup){ 40, 0.008 };
	const double L = s.cells_along * MK_CELL;
	const double D = 2.0 * MK_A, b = MK_A + MK_T;
	const double c_mk = sqrt(MK_E * MK_T / (MK_RHO * D));
	const double c_tethered = c_mk / sqrt(1.0 - MK_NU * MK_NU);
	// Lame, plane strain (docs/PHYSICS: u_r(a) = (1+nu) p a^2 / (E (b^2 - a^2)) [(1 - 2 nu) a + b^2 / a]);
	// Bramwell-Hill c^2 = A / (rho dA/dp) = a / (2 rho du_r/dp).
	const double dudp = (1.0 + MK_NU) * MK_A * MK_A / (MK_E * (b * b - MK_A * MK_A)) *
	                    ((1.0 - 2.0 * MK_NU) * MK_A + b * b / MK_A);
	const double c_lame = sqrt(MK_A / (2.0 * MK_RHO * dudp));
	const double U = MK_P_TARGET / (MK_RHO * c_mk);

	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.gravity[0] = def.gravity[1] = def.gravity[2] = 0.0f;
	def.domain_min[0] = 0.0f;
	def.domain_min[1] = def.domain_min[2] = 0.0f;
	def.domain_max[0] = (float)(L + 0.002);
	def.domain_max[1] = def.domain_max[2] = (float)(2.0 * MK_CENTRE);
	def.rest_density = (float)MK_RHO;
	def.viscosity = (float)MK_MU;
	def.stiffness = (float)MK_K;
	def.spacing = (float)MK_DX;
	def.surface_tension = 0.0f;
	def.solver = opts->solver;
	def.num_threads = opts->num_threads;
	if (opts->solver == HSPH_SOLVER_DFSPH)
		def.max_dt = 1e-4f; // the flow is slow (0.1 m/s): its CFL step would skip the wave (3.4 mm/ms)
	hsph_world *w = NULL;
	char error[256];
	if (hsph_world_create(&def, &w, error, sizeof error) != HSPH_OK) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: world: %s", error);
		return;
	}

	// The vessel.
	hsph_tube_mesh_params tp;
	memset(&tp, 0, sizeof tp);
	tp.origin[0] = 0.0f;
	tp.origin[1] = tp.origin[2] = (float)MK_CENTRE;
	tp.inner_radius = (float)MK_A;
	tp.wall_thickness = (float)MK_T;
	tp.length = (float)L;
	tp.segments_around = MK_AROUND;
	tp.segments_along = (uint32_t)s.cells_along;
	tp.layers = 1;
	hsph_mesh_data md;
	memset(&md, 0, sizeof md);
	if (hsph_mesh_generate_tube(&tp, &md, error, sizeof error) != HSPH_OK) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: tube: %s", error);
		hsph_world_destroy(w);
		return;
	}
	hsph_mesh_def mdef = hsph_validation_mesh_def(&md, "vessel");
	mdef.young = (float)MK_E;
	mdef.poisson = (float)MK_NU;
	mdef.density = (float)MK_RHO;
	mdef.damping_mass = 300.0f;     // 1/s while the fill settles (a drag on the wall's motion only); 0 from the launch
	mdef.damping_stiffness = 1e-4f;
	mdef.step_interval = 0.0f;
	hsph_mesh_id mesh;
	const double dudp_fem = wall_compliance(&tp, &mdef, s.cells_along + 1, opts, &out->steps);
	const double c_fem = dudp_fem > 0.0 ? sqrt(MK_A / (2.0 * MK_RHO * dudp_fem)) : NAN;
	if (opts->log)
		fprintf(opts->log, "moens_korteweg: the wall alone under 100 Pa: du_r/dp = %.4g m/Pa (Lame, plane strain: "
		        "%.4g, %+.1f %%), its Bramwell-Hill speed %.3f m/s\n",
		        dudp_fem, dudp, (dudp_fem / dudp - 1.0) * 100.0, c_fem);
	hsph_result r = hsph_world_add_mesh(w, &mdef, &mesh);
	hsph_mesh_data_free(&md);
	mdef.nodes = NULL, mdef.tets = NULL; // freed; hsph_mesh_set_parameters() ignores the geometry
	if (r != HSPH_OK) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: mesh: %s", hsph_world_last_error(w));
		hsph_world_destroy(w);
		return;
	}
	const float big = 1.0f;
	const float lo0[3] = { -big, -big, -big }, hi0[3] = { 1e-4f, big, big };
	const float lo1[3] = { (float)L - 1e-4f, -big, -big }, hi1[3] = { big, big, big };
	hsph_mesh_fix_nodes_in_box(w, mesh, lo0, hi0, 1, NULL);
	hsph_mesh_fix_nodes_in_box(w, mesh, lo1, hi1, 1, NULL);

	// The stations: every ring of inner nodes, found from the rest positions.
	hsph_mesh_view mv;
	hsph_mesh_get_view(w, mesh, &mv, sizeof mv);
	const int rings = s.cells_along + 1;
	size_t nn = mv.node_count;
	int *ring_of = malloc(nn * sizeof *ring_of);
	double *r_rest = malloc(nn * sizeof *r_rest);
	int *ring_count = calloc((size_t)rings, sizeof *ring_count);
	double *xi_now = calloc((size_t)rings, sizeof *xi_now);
	mk_series ser;
	memset(&ser, 0, sizeof ser);
	ser.stations = rings;
	if (!ring_of || !r_rest || !ring_count || !xi_now) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: out of memory");
		goto done;
	}
	for (size_t i = 0; i < nn; ++i) {
		const float *q = mv.rest_positions + 3 * i;
		double dy = q[1] - MK_CENTRE, dz = q[2] - MK_CENTRE;
		r_rest[i] = sqrt(dy * dy + dz * dz);
		ring_of[i] = r_rest[i] < MK_A + 0.5 * MK_T ? (int)lround(q[0] / MK_CELL) : -1;
		if (ring_of[i] >= 0)
			ring_count[ring_of[i]]++;
	}

	// The piston: a square plate 11 mm wide (the tube is 9 mm) in the plane x = MK_X_PISTON.
	const double hw = 0.0055;
	float plate[12] = {
		(float)MK_X_PISTON, (float)(MK_CENTRE - hw), (float)(MK_CENTRE - hw),
		(float)MK_X_PISTON, (float)(MK_CENTRE + hw), (float)(MK_CENTRE - hw),
		(float)MK_X_PISTON, (float)(MK_CENTRE + hw), (float)(MK_CENTRE + hw),
		(float)MK_X_PISTON, (float)(MK_CENTRE - hw), (float)(MK_CENTRE + hw),
	};
	const uint32_t plate_tris[6] = { 0, 1, 2, 0, 2, 3 };
	hsph_host_surface_id piston;
	r = hsph_world_add_host_surface(w, 4, plate, 2, plate_tris, &piston);
	if (r != HSPH_OK) {
		hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
		                     "%s", hsph_world_last_error(w));
		goto done;
	}

	// The closed end: the same plate, still, as far inside the last ring as the piston is inside the
	// first (the tube's annular end faces, pseudo-particles too, are then beyond h of the fluid).
	float endplate[12];
	for (int v = 0; v < 4; ++v) {
		endplate[3 * v + 0] = (float)(L - MK_X_PISTON);
		endplate[3 * v + 1] = plate[3 * v + 1];
		endplate[3 * v + 2] = plate[3 * v + 2];
	}
	hsph_host_surface_id endcap;
	r = hsph_world_add_host_surface(w, 4, endplate, 2, plate_tris, &endcap);
	if (r != HSPH_OK) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "%s", hsph_world_last_error(w));
		goto done;
	}

	// The lumen: rings of particles one spacing apart, the outermost dx/2 inside the circle of the
	// 12-gon's area (radius R_f, pi R_f^2 = 3 a^2), each ring with round(2 pi r / dx) particles, so
	// that every particle stands for dx^2 of the cross-section and the first layer sits at the
	// coupling's r0 from the wall (a cubic lattice cut by the polygon, sites at least dx/2 inside,
	// filled 20 % too little: 60 columns for the 75 of the area, and left the fluid slack); slices
	// along the axis MK_OVERFILL closer than dx, for a background pressure that keeps the fluid
	// pressed to the wall (a clamped deficit is slack the pulse would first take up).
	{
		const double R_f = sqrt(0.5 * MK_AROUND * sin(2.0 * M_PI / MK_AROUND) / M_PI) * MK_A;
		const double sx = MK_DX / (1.0 + MK_OVERFILL);
		const int nx = (int)floor((L - 2.0 * MK_X_PISTON) / sx);
		size_t per_slice = 0;
		for (double rr = R_f - 0.5 * MK_DX; rr > 0.25 * MK_DX; rr -= MK_DX)
			per_slice += (size_t)lround(2.0 * M_PI * rr / MK_DX);
		per_slice += 1;
		float *pos = malloc(3 * sizeof *pos * (size_t)nx * per_slice);
		if (!pos) {
			hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: out of memory");
			goto done;
		}
		size_t n = 0;
		for (int i = 0; i < nx; ++i) {
			double x = MK_X_PISTON + (i + 0.5) * sx;
			int ring = 0;
			for (double rr = R_f - 0.5 * MK_DX; rr > 0.25 * MK_DX; rr -= MK_DX, ++ring) {
				long m = lround(2.0 * M_PI * rr / MK_DX);
				// Successive slices and rings turned by half a place, so no two line up axially.
				double phase = 0.5 * ((i + ring) % 2);
				for (long q = 0; q < m; ++q) {
					double th = 2.0 * M_PI * (q + phase) / (double)m;
					pos[3 * n + 0] = (float)x;
					pos[3 * n + 1] = (float)(MK_CENTRE + rr * cos(th));
					pos[3 * n + 2] = (float)(MK_CENTRE + rr * sin(th));
					++n;
				}
			}
			pos[3 * n + 0] = (float)x;
			pos[3 * n + 1] = (float)MK_CENTRE;
			pos[3 * n + 2] = (float)MK_CENTRE;
			++n;
		}
		r = n ? hsph_world_add_particles(w, n, pos, NULL, NULL) : HSPH_ERROR_INVALID_ARGUMENT;
		free(pos);
		if (r != HSPH_OK) {
			hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: particles: %s",
			                     hsph_world_last_error(w));
			goto done;
		}
		if (opts->log)
			fprintf(opts->log,
			        "moens_korteweg: tube %.0f mm (%d x %d x 1 cells, %zu tets), a = %.1f mm, t = %.1f mm, "
			        "E = %.0f Pa; %zu particles (dx = %.1f mm); c_MK = %.3f m/s (D = 2a), thin tethered "
			        "%.3f, thick (Lame) %.3f; piston U = %.3f m/s for %.0f ms after %.0f ms\n",
			        L * 1e3, MK_AROUND, s.cells_along, mv.tet_count, MK_A * 1e3, MK_T * 1e3, MK_E, n,
			        MK_DX * 1e3, c_mk, c_tethered, c_lame, U, MK_PULSE * 1e3, s.settle * 1e3);
	}

	// Run: the piston's plane is set before each step to where it is at the step's start, with its
	// velocity then. Until the last station has seen its first peak (or a cap: half c_MK's time).
	const int last = (int)floor((L - MK_LAST_GAP) / MK_CELL + 1e-9);
	const int first = (int)ceil(MK_FIRST / MK_CELL - 1e-9);
	const double t_cap = s.settle + 0.5 * MK_PULSE + last * MK_CELL / (0.7 * c_mk) + 0.002 + MK_HALF;
	double alpha_sum = 0.0;
	long alpha_n = 0;
	int launched = 0;
	double baseline_sum[64] = { 0 };
	long baseline_n = 0;
	if (rings > 64) {
		hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: too many rings");
		goto done;
	}
	for (;;) {
		double t = hsph_world_time(w);
		if (t >= t_cap)
			break;
		double xp, vp;
		piston_motion(t - s.settle, U, &xp, &vp);
		float pp[12], pv[12];
		for (int v = 0; v < 4; ++v) {
			pp[3 * v + 0] = (float)(MK_X_PISTON + xp);
			pp[3 * v + 1] = plate[3 * v + 1];
			pp[3 * v + 2] = plate[3 * v + 2];
			pv[3 * v + 0] = (float)vp;
			pv[3 * v + 1] = pv[3 * v + 2] = 0.0f;
		}
		hsph_host_surface_update(w, piston, pp, pv);
		// Settling: the fill's own waves (its overfill inflating the tube, the lattice finding the
		// wall) ring along the tube for many round trips at blood's viscosity; a viscosity of
		// MK_MU_SETTLE damps them at ~8 nu / a^2 = 900 1/s (Poiseuille's decay) until the launch.
		{
			float *mu = NULL;
			size_t nmu = 0;
			if (hsph_world_viscosity_values(w, &mu, &nmu) == HSPH_OK)
				for (size_t i = 0; i < nmu; ++i)
					mu[i] = (float)(t < s.settle ? MK_MU_SETTLE : MK_MU);
		}
		if (!launched && t >= s.settle) {
			mdef.damping_mass = 0.0f;
			if (hsph_mesh_set_parameters(w, mesh, &mdef) != HSPH_OK) {
				hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "%s", hsph_world_last_error(w));
				goto done;
			}
			launched = 1;
		}
		r = hsph_world_step(w, HSPH_DT_AUTO);
		if (r != HSPH_OK) {
			hsph_validation_fail(out, r == HSPH_ERROR_UNSUPPORTED ? HSPH_VALIDATION_UNSUPPORTED : HSPH_VALIDATION_FAILED,
			                     "%s", hsph_world_last_error(w));
			goto done;
		}
		out->steps++;
		hsph_step_stats st;
		hsph_world_get_step_stats(w, &st, sizeof st);
		alpha_sum += st.gradient_scale;
		alpha_n++;
		hsph_mesh_get_view(w, mesh, &mv, sizeof mv);
		for (int k = 0; k < rings; ++k)
			xi_now[k] = 0.0;
		for (size_t i = 0; i < nn; ++i) {
			if (ring_of[i] < 0)
				continue;
			const float *q = mv.positions + 3 * i;
			double dy = q[1] - MK_CENTRE, dz = q[2] - MK_CENTRE;
			xi_now[ring_of[i]] += sqrt(dy * dy + dz * dz) - r_rest[i];
		}
		for (int k = 0; k < rings; ++k)
			xi_now[k] /= ring_count[k];
		double tn = hsph_world_time(w);
		// The baseline: the last millisecond of settling, subtracted from every later sample.
		if (tn <= s.settle && tn > s.settle - 0.0005) {
			for (int k = 0; k < rings; ++k)
				baseline_sum[k] += xi_now[k];
			baseline_n++;
		}
		if (tn > s.settle && baseline_n > 0)
			for (int k = 0; k < rings; ++k)
				xi_now[k] -= baseline_sum[k] / baseline_n;
		if (series_push(&ser, tn, xi_now) != 0) {
			hsph_validation_fail(out, HSPH_VALIDATION_FAILED, "moens_korteweg: out of memory");
			goto done;
		}
		if (opts->log && out->steps % 200 == 0)
			fprintf(opts->log, "moens_korteweg: step %ld, t = %.2f ms, dt = %.1f us, xi(first) = %.2f um, "
			        "xi(last) = %.2f um, v_max = %.3f m/s, rho %.1f..%.1f\n",
			        out->steps, tn * 1e3, st.dt * 1e6, xi_now[first] * 1e6, xi_now[last] * 1e6,
			        st.v_max, st.rho_min, st.rho_max);
	}

	// The arrivals and the fit.
	{
		double xs[64], ts[64], peaks[64];
		int m = 0;
		for (int k = first; k <= last; ++k) {
			double pk = 0.0;
			// The window admits speeds from 0.7 to 2 c_MK: it opens after the launch's own jolt
			// (the viscosity back to blood's, felt along the whole tube at once) and closes before
			// the closed end's reflection.
			double t_from = s.settle + k * MK_CELL / (2.0 * c_mk);
			double t_to = s.settle + 0.5 * MK_PULSE + k * MK_CELL / (0.7 * c_mk) + 0.002;
			double ta = arrival_time(&ser, k, t_from, t_to, MK_HALF, &pk);
			if (ta < 0.0)
				continue;
			xs[m] = k * MK_CELL;
			ts[m] = ta;
			peaks[m] = pk;
			++m;
		}
		const double alpha = alpha_n ? alpha_sum / alpha_n : 1.0;
		const double c_sound = opts->solver == HSPH_SOLVER_DFSPH ? INFINITY : sqrt(alpha * MK_K);
		const double c_corr = 1.0 / sqrt(1.0 / (c_lame * c_lame) + 1.0 / (c_sound * c_sound));
		const double c_fem_corr = 1.0 / sqrt(1.0 / (c_fem * c_fem) + 1.0 / (c_sound * c_sound));
		double c_meas = NAN, rms = NAN;
		if (m >= 3) {
			double mt = 0.0, mx = 0.0;
			for (int i = 0; i < m; ++i)
				mt += ts[i], mx += xs[i];
			mt /= m, mx /= m;
			double stt = 0.0, stx = 0.0;
			for (int i = 0; i < m; ++i)
				stt += (ts[i] - mt) * (ts[i] - mt), stx += (ts[i] - mt) * (xs[i] - mx);
			c_meas = stx / stt;
			double ss = 0.0;
			for (int i = 0; i < m; ++i) {
				double e = xs[i] - (mx + c_meas * (ts[i] - mt));
				ss += e * e;
			}
			rms = sqrt(ss / m);
			// The plot: arrival time against position, with the lines of c_MK and of the corrected
			// speed through the fit's centre.
			double tm[64], tl[64], tc[64], xmm[64];
			for (int i = 0; i < m; ++i) {
				xmm[i] = xs[i] * 1e3;
				tm[i] = ts[i] * 1e3;
				tl[i] = (mt + (xs[i] - mx) / c_mk) * 1e3;
				tc[i] = (mt + (xs[i] - mx) / c_corr) * 1e3;
			}
			const double *ys[3] = { tm, tl, tc };
			hsph_validation_plot(opts, opts->solver == HSPH_SOLVER_DFSPH ? "moens_korteweg_dfsph.png"
			                                                             : "moens_korteweg_wcsph.png",
			                     xmm, ys, 3, m);
		}
		if (opts->log) {
			fprintf(opts->log, "moens_korteweg: %d stations, %zu samples to t = %.2f ms\n", m, ser.n,
			        ser.n ? ser.t[ser.n - 1] * 1e3 : 0.0);
			for (int i = 0; i < m; ++i)
				fprintf(opts->log, "moens_korteweg:   x = %5.1f mm: arrival %.3f ms, steepest rise %.2f um/ms\n",
				        xs[i] * 1e3, ts[i] * 1e3, peaks[i] * 1e3);
			fprintf(opts->log,
			        "moens_korteweg: measured c = %.3f m/s (rms %.2f mm off the line); c_MK = %.3f (%+.1f %%); "
			        "thick wall (Lame, plane strain) %.3f; with the fluid's c_sound = %.2f m/s (alpha %.3f): "
			        "%.3f (%+.1f %%); thin, tethered %.3f\n",
			        c_meas, rms * 1e3, c_mk, (c_meas / c_mk - 1.0) * 100.0, c_lame, c_sound, alpha, c_corr,
			        (c_meas / c_corr - 1.0) * 100.0, c_tethered);
			fprintf(opts->log, "moens_korteweg: against the discrete wall's %.3f m/s with the fluid's compressibility: "
			        "%.3f (%+.1f %%)\n", c_fem, c_fem_corr, (c_meas / c_fem_corr - 1.0) * 100.0);
		}
		FILE *csv = hsph_validation_open_output(opts, opts->solver == HSPH_SOLVER_DFSPH
		                                                  ? "moens_korteweg_dfsph.csv"
		                                                  : "moens_korteweg_wcsph.csv");
		if (csv) {
			fprintf(csv, "# c_measured %.6g m/s, c_MK %.6g, c_lame %.6g, c_corrected %.6g, c_sound %.6g, "
			        "c_wall_fem %.6g, c_wall_fem_corrected %.6g\n",
			        c_meas, c_mk, c_lame, c_corr, c_sound, c_fem, c_fem_corr);
			fprintf(csv, "# station_mm,arrival_ms,steepest_rise_um_per_ms\n");
			for (int i = 0; i < m; ++i)
				fprintf(csv, "# %.1f,%.5f,%.4f\n", xs[i] * 1e3, ts[i] * 1e3, peaks[i] * 1e3);
			fprintf(csv, "t_ms");
			for (int k = 0; k < rings; ++k)
				fprintf(csv, ",xi_%.0fmm_um", k * MK_CELL * 1e3);
			fprintf(csv, "\n");
			for (size_t i = 0; i < ser.n; ++i) {
				fprintf(csv, "%.5f", ser.t[i] * 1e3);
				for (int k = 0; k < rings; ++k)
					fprintf(csv, ",%.4f", ser.xi[i * rings + k] * 1e6);
				fprintf(csv, "\n");
			}
			fclose(csv);
		}
		hsph_validation_row *row = hsph_validation_add_percent(out, "pulse speed vs c_MK = sqrt(E t/(rho D))", c_meas,
		                                                       c_mk, "m/s", c_mk, 15.0);
		// wcsph's miss is documented (docs/validation.md, 6: the slack of the fluid's density at the curved
		// wall, which a compression fills before it pushes the wall); dfsph's row is asserted.
		if (opts->solver == HSPH_SOLVER_WCSPH)
			hsph_validation_known_miss(row);
		if (!(fabs(c_meas / c_mk - 1.0) <= 0.15))
			snprintf(out->limited_by, sizeof out->limited_by,
			         "the wall: 1 layer of linear tets is %.0f %% stiffer than Lame (its speed %.2f m/s against "
			         "Lame's %.2f), %.2f with c_sound %.1f m/s; measured %.2f = %+.0f %% of that%s",
			         (dudp / dudp_fem - 1.0) * 100.0, c_fem, c_lame, c_fem_corr, c_sound, c_meas,
			         (c_meas / c_fem_corr - 1.0) * 100.0,
			         opts->solver == HSPH_SOLVER_WCSPH ? " (wcsph: the fluid at the wall is softer than its c_sound)" : "");
	}

done:
	free(ring_of);
	free(r_rest);
	free(ring_count);
	free(xi_now);
	free(ser.t);
	free(ser.xi);
	hsph_world_destroy(w);
}

const hsph_validation_case hsph_validation_case_moens_korteweg = {
	"moens_korteweg", "pulse wave speed in the coupled vessel (Moens-Korteweg)", moens_korteweg_run
};
