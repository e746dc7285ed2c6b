// Cases 2 and 3 of docs/validation.md share their world: the vessel's tube (inner radius 3 mm, wall
// 1.5 mm, as scenes/vessel_flow.ini), rigid (hsph_mesh_def.rigid: every node held, still coupled
// through its pseudo-particles as the trainer's vessel is), periodic along its axis x (the coupling
// continues the tube across the seam, docs/coupling.md), filled with fluid at rest and driven by a
// uniform acceleration along the axis (a pressure gradient G = rho a that a periodic tube cannot hold
// as a pressure). The profile is sampled in rings about the axis.
//
// The fill starts a little off its rest state (rings of particles against a wall of pseudo-particles)
// and breathes radially at ~40 mm/s, four times the flow to be measured; the first layer, pressed
// into the wall's corrugation of pseudo-particles, then slides along it (measured: a fill moved by
// 50 um along the axis, without friction, reached 14 mm/s mean in 5 ms). So the fill settles first
// for TUBE_SETTLE at TUBE_MU_SETTLE (its breathing then decays at ~5.8 nu / R^2 = 600 1/s, e^-6) with
// no drive, and the flow's time t = 0 is the end of settling.
#ifndef HSPH_VALIDATE_TUBE_FLOW_H
#define HSPH_VALIDATE_TUBE_FLOW_H

#include "validate.h"

// The tube and its fluid (docs/validation.md, 2 and 3).
#define TUBE_R 0.003        // m, inner radius of the mesh (the 48-gon's corners)
#define TUBE_WALL 0.0015    // m
#define TUBE_AROUND 48      // cells around: the inner surface a 48-gon, its area 0.29 % below the circle's
#define TUBE_RHO 1060.0     // kg/m^3, blood
#define TUBE_NU 1e-4        // m^2/s: 30x blood's, so that R^2 / nu = 0.09 s (the flow depends on Re and
                            // the Womersley number only, both kept: docs/validation.md)
#define TUBE_SOUND 1.0      // m/s
#define TUBE_SLICES 12      // lattice slices along the periodic length
#define TUBE_SETTLE 0.01    // s
#define TUBE_MU_SETTLE 1.0  // Pa s

typedef struct tube_flow {
	hsph_world *w;
	hsph_mesh_id mesh;
	double dx;              // m, the fluid's spacing
	double radius;          // m: the no-slip radius the analytic flows use, that of the circle with the
	                        // inner 48-gon's area
	double centre;          // m, y and z of the axis
	double length;          // m, the periodic length
	size_t particles;
	double start;           // s, world time at the end of settling: the flow's t = 0
	// The drive: the acceleration along the axis (m/s^2) at the flow's time t (s), from t = 0.
	double (*drive)(double t, void *user);
	void *drive_user;
} tube_flow;

// The no-slip radius of the analytic flows (tube_flow.radius), m.
double tube_flow_radius(void);

// The world at spacing dx (0.6 mm: the trainer's; 0.3 mm), settled, driven from then on by `drive`.
// 0 on success; 1 when the settling blew up (the world is gone, out->limited_by says how: the case
// reports it with tube_flow_blew_up); -1 otherwise, with `out` marked failed. `tf` must stay where it is while the world lives
// (the world's acceleration field points at it).
int tube_flow_create(const hsph_validation_options *opts, double dx, double (*drive)(double t, void *user),
                     void *drive_user, tube_flow *tf, hsph_validation_result *out);
void tube_flow_destroy(tube_flow *tf);

// Steps to the flow's time t (s after settling), counting steps into out->steps; 0 on success, 1 on
// a blow-up (as tube_flow_create; the world is kept for tube_flow_time), -1 with `out` marked failed.
int tube_flow_advance(tube_flow *tf, double t, hsph_validation_result *out);
// A blow-up (1 from the calls above) as a documented missed row: the flow time run (s, negative when
// the settling blew up) against the time planned.
void tube_flow_blew_up(hsph_validation_result *out, double reached, double planned);
// The flow's time now, s.
double tube_flow_time(const tube_flow *tf);

// The mean axial speed u_x of the particles in rings of width dx about the axis (ring b: b dx <= r <
// (b + 1) dx; the last ring holds what lies beyond), their mean radius, and the mean of
// analytic(r, user) over the same particles' radii (NULL: 0), so that the two are compared on the same
// points (a ring's mean of a parabola is not the parabola at the ring's mean radius: u0 dx^2 / (4 R^2),
// 1 % at R = 5 dx). whole[0], whole[1]: the same two means over every particle (the flow rate divided
// by the lumen's area). u, ua, r: tube_flow_rings() each.
typedef double tube_flow_analytic_fn(double r, void *user);
int tube_flow_rings(const tube_flow *tf);
void tube_flow_profile(const tube_flow *tf, tube_flow_analytic_fn *analytic, void *user, double *u, double *ua,
                       double *r, double whole[2]);

#endif
