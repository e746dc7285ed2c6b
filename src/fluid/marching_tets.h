// Case tables of marching tetrahedra on the Kuhn (Freudenthal) split of the lattice cube, for the
// free surface (surface.c, surface_bricks.c).
//
// Why tetrahedra: marching cubes proper has ambiguous faces (two diagonal corners inside, two
// outside) where the cubes on either side of the face may choose different connections and leave
// a hole. Cutting every cube into the same 6 tetrahedra along its main diagonal (0,0,0)-(1,1,1),
// one per ordering of the axes, makes the face diagonals of neighbouring cubes coincide (the split
// is translation invariant), so the tetrahedra form one conforming mesh of the lattice. The
// iso-surface of the linear interpolant on that mesh has no ambiguous case at all: a tetrahedron
// is cut by one triangle (one corner apart from three) or one quadrilateral (two and two), and
// pieces in neighbouring tetrahedra meet edge to edge. The surface is therefore a closed 2-manifold
// wherever the field is classified once per lattice corner.
//
// Every tetrahedron edge joins two corners a <= b (componentwise: the split follows monotone
// paths), so it is the lattice edge "corner a, direction b - a" with a direction in {0,1}^3 \ {0}:
// 3 axis edges, 3 face diagonals and the body diagonal per corner, 7 edges per corner in all.
// The tables are derived here at run time from that construction (nothing is copied from
// elsewhere), in a few microseconds.
#ifndef HSPH_MARCHING_TETS_H
#define HSPH_MARCHING_TETS_H

#include <stdint.h>

// Cube corners are numbered v = x | y << 1 | z << 2 for x, y, z in {0, 1}.
#define MT_TETS 6

// An edge of the cube's split: its lower corner (bits 0-2) and its direction mask (bits 3-5, 1..7).
#define MT_EDGE(low, dir) ((uint8_t)((low) | ((dir) << 3)))
#define MT_EDGE_LOW(e) ((unsigned)(e) & 7u)
#define MT_EDGE_DIR(e) ((unsigned)(e) >> 3)

// The piece of surface in one tetrahedron for one in/out pattern of its 4 corners.
typedef struct mt_case {
	uint8_t count;            // 0 (no surface), 3 (triangle) or 4 (quadrilateral)
	uint8_t edge[4];          // cut edges in order, counter-clockwise seen from outside
} mt_case;

typedef struct mt_tables {
	uint8_t tet[MT_TETS][4];           // cube corners of each tetrahedron, along its monotone path
	mt_case cases[MT_TETS][16];        // by the inside bits of the tetrahedron's corners (bit k: tet[t][k])
	uint8_t cube_triangles[256];       // triangles of a whole cube by the inside bits of its 8 corners
} mt_tables;

// Fill the tables. "Inside" is the side of higher field values; the triangles are oriented with
// their normal (p1 - p0) x (p2 - p0) pointing outside.
void hsph__mt_tables_build(mt_tables *t);

#endif
