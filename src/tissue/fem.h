// The tissue's one door to the world (docs/architecture.md): the world owns an array of fem_mesh
// pointers (world.h); hsph__fem_step and hsph__fem_destroy_all are the calls the step and the
// destructor make. The rest of the tissue (fem_mesh.h) never sees the world.
#ifndef HSPH_FEM_H
#define HSPH_FEM_H

#include "tissue/fem_mesh.h"
#include "world/world.h"

// Step every mesh of the world by dt (after the fluid). HSPH_OK or an error recorded with
// hsph__world_fail (e.g. an inverted element, a solve that produced NaN); on an error no mesh moves.
hsph_result hsph__fem_step(hsph_world *w, double dt);

// Free every mesh (called by hsph_world_destroy).
void hsph__fem_destroy_all(hsph_world *w);

#endif
