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
// Periodic axes (hsph_world_def.periodic_axes) have no walls but a seam: the same images, translated
// by the box's length L_a instead of reflected. A particle within reach of the face at min sees the
// particles within reach of the face at max through images x_j - L_a, and the other way round, so a
// pair across the seam is seen at its minimum-image distance (the domain is at least 2 reach wide).
// A seam's image is the particle itself, moved: its velocity, pressure and normal are j's, with no
// hydrostatic continuation along the seam's axis (a flow driven along a periodic axis by gravity has
// no pressure gradient along it). An image code may mix both (near an edge of a wall and a seam).
//
// The images are found by searching the grid around the particle's own reflection (or translation),
// so nothing is stored; the domain must be at least 2 h (1 + skin) wide on every axis (neighbours.h)
// so a particle is near one face per axis.
#ifndef HSPH_WALLS_H
#define HSPH_WALLS_H

#include <math.h>
#include <stdint.h>

// Neighbour-list entries of images: the particle index with the image code (which axes are
// reflected or, on periodic axes, translated: bit 0 x, bit 1 y, bit 2 z) in the top bits.
#define WALL_IMAGE_SHIFT 29
#define WALL_INDEX_MASK ((1u << WALL_IMAGE_SHIFT) - 1u)
#define WALL_MAX_PARTICLES WALL_INDEX_MASK

typedef struct wall_box {
	float min[3], max[3]; // the box, m
	float h;              // support radius, m
	unsigned periodic;    // bit a: axis a is periodic, a seam instead of two walls
	float length[3];      // max - min, m: the shift of a seam's image
	// The integrator's last-resort clamp (integrator.c): the box, open (-inf, inf) on periodic axes.
	float clamp_min[3], clamp_max[3];
} wall_box;

// What one particle's images need: per axis of its near sides the face's coordinate (a wall) or the
// shift of the images it sees there (a seam: -L_a near the face at min, +L_a near the face at max).
typedef struct wall_frame {
	float at[3];
	unsigned periodic;
} wall_frame;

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

// The frame of a particle whose near sides are `sides` (wall_near_sides).
static inline wall_frame wall_frame_of(const wall_box *wb, unsigned sides)
{
	wall_frame f;
	f.periodic = wb->periodic;
	for (int a = 0; a < 3; ++a) {
		const int at_max = (sides >> (3 + a) & 1u) != 0;
		if (wb->periodic >> a & 1u)
			f.at[a] = at_max ? wb->length[a] : -wb->length[a];
		else
			f.at[a] = at_max ? wb->max[a] : wb->min[a];
	}
	return f;
}

// Where the frame's particle sees the image of a particle at p across the faces in `code`: p
// reflected across the walls, translated across the seams.
static inline void wall_image(const wall_frame *f, unsigned code, const float p[3], float out[3])
{
	for (int a = 0; a < 3; ++a) {
		if (!(code >> a & 1u))
			out[a] = p[a];
		else if (f->periodic >> a & 1u)
			out[a] = p[a] + f->at[a];
		else
			out[a] = 2.0f * f->at[a] - p[a];
	}
}

// The point whose neighbours within reach are the frame's particle's images of `code` (p being that
// particle): its own image the other way, i.e. the inverse of wall_image (a reflection is its own).
static inline void wall_query(const wall_frame *f, unsigned code, const float p[3], float out[3])
{
	for (int a = 0; a < 3; ++a) {
		if (!(code >> a & 1u))
			out[a] = p[a];
		else if (f->periodic >> a & 1u)
			out[a] = p[a] - f->at[a];
		else
			out[a] = 2.0f * f->at[a] - p[a];
	}
}

// The axes an image code reflects (the rest of it translates across seams).
static inline unsigned wall_mirrored(const wall_frame *f, unsigned code)
{
	return code & ~f->periodic;
}

// g . (x_g - x_j) over the reflected axes: the hydrostatic continuation of an image's pressure
// (per unit density). A seam adds nothing: the field is periodic along it.
static inline float wall_hydrostatic(const wall_frame *f, const float g[3], const float xg[3], const float pj[3])
{
	float d[3];
	for (int a = 0; a < 3; ++a)
		d[a] = (f->periodic >> a & 1u) ? 0.0f : xg[a] - pj[a];
	return g[0] * d[0] + g[1] * d[1] + g[2] * d[2];
}

// A coordinate wrapped into [min, max) of periodic axis a: the one rule of the list build and of
// hsph_world_wrap_positions (what the dumps write).
static inline float wall_wrap(const wall_box *wb, int a, float x)
{
	if ((x >= wb->min[a] && x < wb->max[a]) || !isfinite(x))
		return x; // (a non-finite position is the blow-up check's to report, not to hide)
	const double l = wb->length[a];
	double t = (double)x - wb->min[a];
	t -= l * floor(t / l);
	float y = (float)(wb->min[a] + t);
	return y < wb->max[a] && y >= wb->min[a] ? y : wb->min[a];
}

#endif
