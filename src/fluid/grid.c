#include "fluid/grid.h"
#include "base/alloc.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int hsph__grid_init(cell_grid *g, const float domain_min[3], const float domain_max[3], float reach)
{
	memset(g, 0, sizeof *g);
	// Cells a hair wider than reach / 2: hsph__grid_ranges relies on a reach of at most 2 cells, and
	// float rounding in (x - origin) / cell must not push a point across one cell too many.
	double cell = (double)reach * 0.5 * 1.0001;
	size_t cells = 1;
	for (int a = 0; a < 3; ++a) {
		double n = ceil(((double)domain_max[a] - domain_min[a]) / cell);
		if (n < 1.0)
			n = 1.0;
		if (n > GRID_MAX_CELLS)
			return -2;
		g->dims[a] = (int)n;
		cells *= (size_t)n;
		if (cells > GRID_MAX_CELLS)
			return -2;
		g->origin[a] = domain_min[a];
	}
	g->cell = (float)cell;
	g->inv_cell = (float)(1.0 / cell);
	g->cell_count = cells;
	g->cell_start = hsph__mem_calloc(cells + 1, sizeof *g->cell_start);
	return g->cell_start ? 0 : -1;
}

void hsph__grid_free(cell_grid *g)
{
	hsph__mem_free(g->cell_start);
	g->cell_start = NULL;
}

static int clamp_cell(float t, int n)
{
	// Compare in float before converting: a NaN or huge coordinate must not overflow the int.
	if (!(t >= 0.0f))
		return 0;
	if (t >= (float)(n - 1))
		return n - 1;
	return (int)t;
}

void hsph__grid_cell_coords(const cell_grid *g, float x, float y, float z, int c[3])
{
	c[0] = clamp_cell((x - g->origin[0]) * g->inv_cell, g->dims[0]);
	c[1] = clamp_cell((y - g->origin[1]) * g->inv_cell, g->dims[1]);
	c[2] = clamp_cell((z - g->origin[2]) * g->inv_cell, g->dims[2]);
}

static uint32_t linear_cell(const cell_grid *g, const int c[3])
{
	return (uint32_t)(((size_t)c[2] * (size_t)g->dims[1] + (size_t)c[1]) * (size_t)g->dims[0] + (size_t)c[0]);
}

void hsph__grid_sort(cell_grid *g, particle_store *ps)
{
	size_t n = ps->count;
	uint32_t *start = g->cell_start;
	memset(start, 0, (g->cell_count + 1) * sizeof *start);
	for (size_t i = 0; i < n; ++i) {
		int c[3];
		hsph__grid_cell_coords(g, ps->x[i], ps->y[i], ps->z[i], c);
		uint32_t cell = linear_cell(g, c);
		ps->cell[i] = cell;
		start[cell + 1]++;
	}
	for (size_t c = 0; c < g->cell_count; ++c)
		start[c + 1] += start[c];
	// Scatter with start[] itself as the running cursor of each cell, then shift it back.
	for (size_t i = 0; i < n; ++i)
		ps->order[start[ps->cell[i]]++] = (uint32_t)i;
	// start[c] now holds the end of cell c, i.e. the beginning of cell c + 1: shift back.
	memmove(start + 1, start, g->cell_count * sizeof *start);
	start[0] = 0;
	hsph__particles_permute(ps);
	// After the sort the cell of index i is the c with start[c] <= i < start[c + 1].
	for (size_t c = 0; c < g->cell_count; ++c)
		for (uint32_t i = start[c]; i < start[c + 1]; ++i)
			ps->cell[i] = (uint32_t)c;
}

// Cell span [lo, hi] along one axis covering [t - reach, t + reach], clamped into the grid.
static void axis_span(const cell_grid *g, int axis, float t, float reach, int *lo, int *hi)
{
	*lo = clamp_cell((t - reach - g->origin[axis]) * g->inv_cell, g->dims[axis]);
	*hi = clamp_cell((t + reach - g->origin[axis]) * g->inv_cell, g->dims[axis]);
}

// Distance from t to the slab of cell c along an axis. Border cells also hold the particles that
// are outside the domain, so their slab is open towards the outside.
static float slab_distance(const cell_grid *g, int axis, int c, float t)
{
	float lo = c == 0 ? -INFINITY : g->origin[axis] + (float)c * g->cell;
	float hi = c == g->dims[axis] - 1 ? INFINITY : g->origin[axis] + (float)(c + 1) * g->cell;
	return t < lo ? lo - t : (t > hi ? t - hi : 0.0f);
}

int hsph__grid_ranges(const cell_grid *g, const float q[3], float reach, index_range out[GRID_MAX_RANGES])
{
	int x0, x1, y0, y1, z0, z1;
	axis_span(g, 0, q[0], reach, &x0, &x1);
	axis_span(g, 1, q[1], reach, &y0, &y1);
	axis_span(g, 2, q[2], reach, &z0, &z1);
	const float reach2 = reach * reach;
	// The squared slab distances of the rows' y cells, once per call rather than once per row: with
	// the row lookups this function had been a third of a list build (~100 ns per particle).
	float dy2[GRID_MAX_SPAN];
	if (y1 - y0 >= GRID_MAX_SPAN)
		y1 = y0 + GRID_MAX_SPAN - 1; // (a reach of at most 2 cells spans 5)
	for (int y = y0; y <= y1; ++y) {
		float dy = slab_distance(g, 1, y, q[1]);
		dy2[y - y0] = dy * dy;
	}
	const size_t stride_y = (size_t)g->dims[0], stride_z = stride_y * (size_t)g->dims[1];
	const uint32_t *start = g->cell_start;
	int count = 0;
	for (int z = z0; z <= z1; ++z) {
		float dz = slab_distance(g, 2, z, q[2]);
		const float rest = reach2 - dz * dz;
		const uint32_t *row = start + (size_t)z * stride_z + (size_t)y0 * stride_y;
		for (int y = y0; y <= y1; ++y, row += stride_y) {
			if (dy2[y - y0] >= rest || count == GRID_MAX_RANGES)
				continue; // no cell of this row comes within reach
			uint32_t b = row[x0], e = row[x1 + 1];
			out[count].begin = b;
			out[count].end = e;
			count += e > b;
		}
	}
	return count;
}
