// Linked-cell grid over the domain box. Particles are counting-sorted by cell (x fastest) and every
// carried particle array is permuted into that order, so a row of cells along x is one contiguous
// index range. Cells are half the search reach: the rows within reach of a point then hold ~135-166
// candidates at lattice density instead of the ~290 of 27 cells of the full reach.
#ifndef HSPH_GRID_H
#define HSPH_GRID_H

#include <stddef.h>
#include <stdint.h>

#include "fluid/particles.h"

// Upper bound on cells; a larger domain/h ratio is refused (HSPH_ERROR_LIMIT) rather than
// allocating gigabytes.
#define GRID_MAX_CELLS (64u * 1024u * 1024u)

typedef struct cell_grid {
	float origin[3];      // domain_min, m
	float cell;           // cell size, m
	float inv_cell;       // 1 / cell
	int dims[3];          // cells per axis
	size_t cell_count;
	uint32_t *cell_start; // cell_count + 1 entries: particles of cell c are [start[c], start[c+1])
} cell_grid;

// Most rows hsph__grid_ranges returns: a reach of 2 cells spans at most 5 cells per axis.
#define GRID_MAX_RANGES 25
// Cells along one axis that a reach of at most 2 cells can span (5), with room.
#define GRID_MAX_SPAN 8

// A contiguous index range of particles (a row of cells).
typedef struct index_range {
	uint32_t begin, end;
} index_range;

// Size the grid for a domain and a search reach (cells of reach / 2); returns 0, -1 on allocation
// failure, -2 if over GRID_MAX_CELLS.
int hsph__grid_init(cell_grid *g, const float domain_min[3], const float domain_max[3], float reach);
void hsph__grid_free(cell_grid *g);

// Cell coordinates of a point, clamped into the grid (so a particle outside the domain lands in a
// border cell).
void hsph__grid_cell_coords(const cell_grid *g, float x, float y, float z, int c[3]);

// Sort the particles by cell and permute the store. Serial counting sort: stable, so the result does
// not depend on the thread count.
void hsph__grid_sort(cell_grid *g, particle_store *ps);

// Index ranges (rows of cells, after hsph__grid_sort) that hold every particle within `reach` of q,
// reach <= 2 cells; rows whose cells all lie farther than reach are left out. Returns how many.
int hsph__grid_ranges(const cell_grid *g, const float q[3], float reach, index_range out[GRID_MAX_RANGES]);

#endif
