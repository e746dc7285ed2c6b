// Walls of the closed box domain by mirror images (ghost particles).
//
// A fluid particle j within h of a face has an image reflected across it (across two faces near an
// edge, three near a corner). The images carry j's mass, density and pressure and contribute to
// density and forces like fluid particles. Fluid plus images is a mirror-symmetric SPH system, so:
// - a resting lattice continues exactly across the wall and starts at rest density;
// - the wall forces are those of the symmetric system, so energy is conserved (a wall of fixed
//   particles with the pressure mirrored from the particle that sees it, p_b = p_i, is not
//   conservative: it pumped a resting box to 10^4 times its energy in 0.1 s, see docs/physics.md);
// - no particle can cross a face while its pressure is positive (it meets its own image there).
// Under gravity an image's pressure continues the hydrostatic field, p_g = p_j + rho_j g . (x_g - x_j),
// so a column rests on the floor with the right pressure gradient; this term depends on positions
// only and does not pump energy. Images of the velocity are -v_j (no-slip walls).
//
// The images are found by searching the grid around the particle's own reflection, so nothing is
// stored; the domain must be at least 2 h (1 + skin) wide on every axis (neighbours.h) so a particle
// is near one face per axis.
#ifndef HSPH_WALLS_H
#define HSPH_WALLS_H

#include <stdint.h>

// Neighbour-list entries of images: the particle index with the image code (which axes are
// reflected: bit 0 x, bit 1 y, bit 2 z) in the top bits.
#define WALL_IMAGE_SHIFT 29
#define WALL_INDEX_MASK ((1u << WALL_IMAGE_SHIFT) - 1u)
#define WALL_MAX_PARTICLES WALL_INDEX_MASK

typedef struct wall_box {
	float min[3], max[3]; // the box, m
	float h;              // support radius, m
} wall_box;

// Which faces are within `reach` of p: bit a set if axis a has one, bit 3 + a set if that face is
// the max side. The domain is at least 2 reach wide, so there is at most one per axis.
static inline unsigned wall_near_sides(const wall_box *wb, const float p[3], float reach)
{
	unsigned sides = 0;
	for (int a = 0; a < 3; ++a) {
		if (p[a] - wb->min[a] < reach)
			sides |= 1u << a;
		else if (wb->max[a] - p[a] < reach)
			sides |= (1u << a) | (8u << a);
	}
	return sides;
}

// Face coordinates of the axes in `sides` (wall_near_sides).
static inline void wall_faces(const wall_box *wb, unsigned sides, float face[3])
{
	for (int a = 0; a < 3; ++a)
		face[a] = (sides >> (3 + a) & 1u) ? wb->max[a] : wb->min[a];
}

// Reflect p across the faces of the axes in `code`.
static inline void wall_reflect(const float face[3], unsigned code, const float p[3], float out[3])
{
	for (int a = 0; a < 3; ++a)
		out[a] = (code >> a & 1u) ? 2.0f * face[a] - p[a] : p[a];
}

#endif
