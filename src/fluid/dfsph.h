// Divergence-free SPH (dfsph.c): the pressure solves of the dfsph solver, called by the step driver
// (world.c) around the shared force pass.
//
// State carried from step to step (particles.h, permuted with the sort): kappa, the constant-density
// solve's p / rho (m^2/s^2), which a steady flow keeps from step to step whatever dt, so it is the
// warm start as it stands; kappa_v times the dt of its solve (m^2/s), the velocity correction it
// made, so the next warm start is kappa_v dt_old / dt_new (the dt ratio).
#ifndef HSPH_DFSPH_H
#define HSPH_DFSPH_H

#include "world/world.h"

typedef struct dfsph_solve_result {
	uint32_t iterations;
	float error_mean, error_max; // relative density errors (dimensionless)
	int capped;                  // stopped at max_solver_iterations above the tolerance
	int over_budget;             // stopped by the step budget (hsph_world_def.step_budget_ms)
} dfsph_solve_result;

// After the density pass: alpha, p = 0 for the force pass, the divergence-free solve on v_n (with the
// last step's dt; none before the first step), and the force pass's packed records again.
hsph_result hsph__dfsph_prepare(hsph_world *w, dfsph_solve_result *divergence);
// After the force pass and the choice of dt: the statistics at t_n, v* = v + dt a, the constant-
// density solve, p = kappa rho, the pressure force of each boundary pair (w->boundary.force) and the
// solves' statistics. The step driver then applies the contact constraint and drifts, x += dt v*
// (hsph__integrate_drift).
void hsph__dfsph_advance(hsph_world *w, double dt, const dfsph_solve_result *divergence);

#endif
